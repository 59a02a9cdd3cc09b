#pragma once
/// Upper bounds of the values that size memory or time, and sane ranges of physical values. Config
/// schemas state them as constraints in Serialize() (core/yaml_io.h), so a value past a limit is a
/// located ConfigError that names the limit ("'num_points' in task.pointcloud = 1e+08 is out of range:
/// expected 0.0 <= num_points <= 65536.0"); the command line checks its counts against the same numbers
/// (apps/arg_checks.h). They are far above real use (the shipped configs stay 10-1000x below them) and
/// exist to turn a typo or a damaged file into an error instead of an allocation of gigabytes, a run
/// that never ends, or a simulation of nonsense. README "Reliability" lists them.

#include <cstdint>

namespace difftop::limits {

// Sizes and counts.
inline constexpr double kMaxPoints = 65536;             // points per point cloud
inline constexpr double kMaxImageSide = 1024;           // camera / image width and height, pixels
inline constexpr double kMaxBatch = 65536;              // training batch size
inline constexpr double kMaxTrainSteps = 1e8;           // training steps (and schedule / logging steps)
inline constexpr double kMaxEpisodes = 1e6;             // demonstration and evaluation episodes
inline constexpr double kMaxHorizonSteps = 100000;      // control steps per episode
inline constexpr double kMaxLayerWidth = 8192;          // hidden / latent / channel widths of a network
inline constexpr double kMaxSamples = 1e6;              // samples drawn per inference (IBC, MPPI-like)

// Physical values (SI units).
inline constexpr double kMaxGravity = 100.0;            // |g|, m/s^2 (about 10 g)
inline constexpr double kMinLength = 1e-4;              // object and robot sizes, m
inline constexpr double kMaxLength = 10.0;
inline constexpr double kMaxPosition = 10.0;            // |coordinate| of a position, m
inline constexpr double kMaxAngle = 10.0;               // |angle|, rad (one turn is 6.28)
inline constexpr double kMaxMass = 1000.0;              // kg
inline constexpr double kMaxFriction = 100.0;           // friction coefficients
inline constexpr double kMaxForce = 1e5;                // N
inline constexpr double kMaxSpeed = 100.0;              // m/s
inline constexpr double kMaxDeltaPos = 1.0;             // largest action step of the end effector, m
inline constexpr double kMaxDeltaYaw = 3.2;             // largest yaw step, rad (about pi)
inline constexpr double kMaxDepth = 1000.0;             // camera far plane and depth cut-off, m

}  // namespace difftop::limits
