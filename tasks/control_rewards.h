#pragma once
/// The reward shaping of DeepMind Control (dm_control/utils/rewards.py), for the control tasks' DMC
/// rewards, and the action clipping of the tasks that apply their own actions.

namespace difftop {

enum class Sigmoid { kGaussian, kLinear, kQuadratic };

/// dm_control's tolerance(x, bounds=(lower, upper), margin, sigmoid, value_at_margin): 1 when lower <= x
/// <= upper; outside, with margin 0, 0; else sigmoid(d) for d = the distance to the nearer bound over
/// margin, scaled so that sigmoid(1) = value_at_margin:
///   gaussian  exp(-0.5 (d s)^2), s = sqrt(-2 ln value_at_margin)   (0 < value_at_margin < 1)
///   linear    1 - d s if d s < 1 else 0, s = 1 - value_at_margin   (0 <= value_at_margin < 1)
///   quadratic 1 - (d s)^2 if d s < 1 else 0, s = sqrt(1 - value_at_margin)
/// Throws std::invalid_argument for lower > upper, margin < 0 or value_at_margin out of its range.
double Tolerance(double x, double lower, double upper, double margin, Sigmoid sigmoid, double value_at_margin);

/// An action component clipped to [-1, 1]; NaN becomes 0 (as Robot::SetAction treats it).
double ClipAction(float a);

}  // namespace difftop
