#pragma once
/// A Gaussian-mixture action head (robomimic's GMM actor, used by BC-RNN for multimodal demonstrations):
/// a network outputs, per column, the raw parameters of a mixture of `modes` diagonal Gaussians over the
/// na action components; training minimizes the mixture's negative log-likelihood of the demonstrated
/// action, and acting takes the most likely component's mean (or a seeded sample).
///
///   const int rows = GmmParamRows(config.modes, na);          // the head's output rows
///   Eigen::MatrixXf dparams;
///   const double nll = GmmNegLogLikelihood<float>(params, actions, config.modes, config.min_std, &dparams);
///   Eigen::VectorXf a = GmmAct<float>(params.col(0), na, config, &rng);   // per config.test_action
///
/// Parameter column layout (rows, K = modes; component k's rows are contiguous within each block):
///   m  rows [0, K na):        rows k na .. k na + na - 1: mean of component k before tanh
///   s  rows [K na, 2 K na):   the same for the standard deviation before softplus
///   l  rows [2 K na, K (2 na + 1)): logit of component k at row 2 K na + k
/// The distribution (robomimic, models/policy_nets.py GMMActorNetwork with use_tanh false):
///   mu_k = tanh(m_k) (means bounded in [-1, 1], the action box), sigma_k = softplus(s_k) + min_std,
///   w = softmax(l),  p(a) = sum_k w_k prod_d N(a_d; mu_kd, sigma_kd^2).
/// softplus(x) = log(1 + exp(x)), evaluated as max(x, 0) + log1p(exp(-|x|)).
///
/// Numerics: the log-likelihood is a log-sum-exp over components (shifted by the maximum), so a column
/// whose components all sit far from the action stays finite. With min_std = 1e-4 (robomimic's default)
/// the likelihood can grow very large on memorized data: the loss is then negative and unbounded below,
/// which is expected of a density.
///
/// Thread-safety: free functions; they write only their outputs.

#include <Eigen/Core>
#include <string>

#include "core/nn/layer.h"
#include "core/rng.h"
#include "core/yaml_io.h"

namespace difftop {

/// How a GMM head acts (GmmConfig::test_action).
enum class GmmTestAction { kMode, kSampleMean, kSample };
DIFFTOP_ENUM_NAMES(GmmTestAction, {GmmTestAction::kMode, "mode"}, {GmmTestAction::kSampleMean, "sample_mean"},
                   {GmmTestAction::kSample, "sample"})

struct GmmConfig {
  /// Off: the head predicts the action directly (MSE).
  bool enabled = false;
  /// Mixture components (robomimic: 5).
  int modes = 5;
  /// Added to every softplus standard deviation (robomimic: 1e-4).
  double min_std = 1e-4;
  /// Acting: mode = the mean of the component with the largest weight (deterministic); sample_mean =
  /// a component drawn by weight, its mean (robomimic's low_noise_eval); sample = a draw from the
  /// whole mixture. Draws use the policy's Rng, seeded by Reset.
  GmmTestAction test_action = GmmTestAction::kMode;

  template <class A>
  void Serialize(A* a) {
    a->Visit("enabled", &enabled);
    a->Visit("modes", &modes, Constraint::Range(1, 64));
    a->Visit("min_std", &min_std, Constraint::Range(1e-8, 1.0));
    a->Visit("test_action", &test_action);
  }
};

/// Rows of one parameter column: modes (2 action_dim + 1).
inline int GmmParamRows(int modes, int action_dim) { return modes * (2 * action_dim + 1); }

/// Sum over columns c of -log p(actions.col(c) | params.col(c)). params: GmmParamRows(modes, na) x N,
/// actions: na x N. When dparams is not null it receives d(sum)/d(params) (same shape). Throws
/// std::invalid_argument on mismatched shapes.
template <class T>
double GmmNegLogLikelihood(const nn::Matrix<T>& params, const nn::Matrix<T>& actions, int modes,
                           double min_std, nn::Matrix<T>* dparams);

/// Index of the component with the largest logit (ties: the lowest index) of one parameter column.
template <class T>
int GmmMostLikelyComponent(const Eigen::Ref<const nn::Vector<T>>& params, int action_dim, int modes);

/// The action of one parameter column per config.test_action (see GmmConfig); `rng` is used by the
/// sampling modes only (may be null for "mode").
template <class T>
nn::Vector<T> GmmAct(const Eigen::Ref<const nn::Vector<T>>& params, int action_dim, const GmmConfig& config,
                     Rng* rng);

}  // namespace difftop
