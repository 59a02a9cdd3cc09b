#pragma once
/// MPPI over a latent model (TD-MPC's planner, Hansen et al. 2022, as its reference implementation plans):
///
///   mean = 0, std = max_std (A x H); with a warm start, mean[0..H-2] = the previous plan's mean[1..H-1]
///   pi trajectories: mixture_coef * num_samples rollouts of the latent policy (noise
///   request.policy_noise_std), fixed for all iterations
///   repeat `iterations` times:
///     samples = clamp(mean + std * N(0, 1), -1, 1) (num_samples) + the pi trajectories
///     G = EstimateValue(samples) (rl/planner.h); elites = the num_elites best
///     w = exp(temperature (G_e - max G_e)) / sum; mean' = sum w a_e; std' = sqrt(sum w (a_e - mean')^2)
///     std = clamp(std', min_std, max_std); mean = momentum mean + (1 - momentum) mean'
///   the action: the first action of one elite drawn with probability w, plus std[0] * N(0, 1) noise
///   unless evaluating, clamped to [-1, 1]. The final mean is kept for the next step's warm start.
///
/// Determinism: every draw comes from the Rng passed to Plan; ties in the elite ranking go to the lower
/// sample index.

#include <vector>

#include "core/yaml_io.h"
#include "rl/planner.h"

namespace difftop {

struct MppiConfig {
  int iterations = 6;
  int num_samples = 512;
  int num_elites = 64;
  /// Fraction of num_samples added as latent-policy rollouts.
  double mixture_coef = 0.05;
  double temperature = 0.5;
  double momentum = 0.1;
  double max_std = 2.0;

  template <class A>
  void Serialize(A* a) {
    a->Visit("iterations", &iterations, Constraint::Range(1, 100));
    a->Visit("num_samples", &num_samples, Constraint::Range(1, 100000));
    a->Visit("num_elites", &num_elites, Constraint::Range(1, 100000));
    a->Visit("mixture_coef", &mixture_coef, Constraint::Range(0.0, 1.0));
    a->Visit("temperature", &temperature, Constraint::Positive());
    a->Visit("momentum", &momentum, Constraint::Range(0.0, 1.0));
    a->Visit("max_std", &max_std, Constraint::Positive());
    a->Require(num_elites <= num_samples + static_cast<int>(mixture_coef * num_samples),
               "num_elites must not exceed the samples (num_samples + mixture_coef * num_samples)");
  }
};

class Mppi final : public Planner {
 public:
  /// Throws std::invalid_argument ("Mppi: invalid config: ...") for a config that breaks its constraints.
  explicit Mppi(const MppiConfig& config);
  Eigen::VectorXf Plan(PlanningModel* model, const Eigen::VectorXf& z0, const PlanRequest& request,
                       Rng* rng) override;
  /// The mean of the last plan (A x H: one column per step), for the warm start and for tests.
  const Eigen::MatrixXf& mean() const { return mean_; }
  const MppiConfig& config() const { return config_; }

 private:
  void InitialMean(int horizon, int action_dim, bool first_step);
  void PolicyTrajectories(PlanningModel* model, const Eigen::VectorXf& z0, const PlanRequest& request,
                          Rng* rng);
  void SampleActions(const Eigen::MatrixXf& std, Rng* rng);
  // Refits mean and std to the elites; returns the elites' weights and fills elites_.
  Eigen::VectorXf FitElites(const Eigen::RowVectorXf& value, const PlanRequest& request,
                            Eigen::MatrixXf* std);

  MppiConfig config_;
  Eigen::MatrixXf mean_;                  // A x H
  std::vector<Eigen::MatrixXf> actions_;  // H matrices, A x (num_samples + num_pi)
  std::vector<Eigen::MatrixXf> pi_actions_;
  std::vector<int> elites_;
};

}  // namespace difftop
