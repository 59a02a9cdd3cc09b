#pragma once
/// The encoders, in one include (what the policies use):
///   - perception/encoder.h: the Encoder<T> interface (Encode, Backward, the [features; proprio] layout);
///   - perception/encoder_config.h: EncoderKind and EncoderConfig (the `encoder:` map of every policy);
///   - perception/encoder_registry.h: the registry and MakeEncoder<T>(config, obs_mode, dims, n_obs, rng);
///   - perception/encoders/: StateEncoder (state MLP), ImageEncoder (DrQ / TD-MPC CNN), PointNetEncoder.
///
///   EncoderConfig config = LoadYamlFile<EncoderConfig>("bc.yaml", "encoder");  // or from a policy config
///   std::unique_ptr<Encoder<float>> enc = MakeEncoder<float>(config, "rgb", dataset.dims(), /*n_obs=*/2, &rng);
///
/// Adding an encoder: docs/adding_an_encoder.md.

#include "perception/encoder.h"
#include "perception/encoder_config.h"
#include "perception/encoder_registry.h"
#include "perception/encoders/image_encoder.h"
#include "perception/encoders/pointnet_encoder.h"
#include "perception/encoders/state_encoder.h"
