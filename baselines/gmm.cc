#include "baselines/gmm.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace difftop {
namespace {

constexpr double kHalfLog2Pi = 0.91893853320467274178;  // 0.5 log(2 pi)

double Softplus(double x) { return std::max(x, 0.0) + std::log1p(std::exp(-std::abs(x))); }
double Sigmoid(double x) {
  if (x >= 0) return 1.0 / (1.0 + std::exp(-x));
  const double e = std::exp(x);
  return e / (1.0 + e);
}

// log-sum-exp of v (finite for finite inputs).
double LogSumExp(const std::vector<double>& v) {
  const double m = *std::max_element(v.begin(), v.end());
  double s = 0.0;
  for (double x : v) s += std::exp(x - m);
  return m + std::log(s);
}

void CheckColumn(Eigen::Index rows, int action_dim, int modes, const char* who) {
  if (action_dim < 1 || modes < 1 || rows != GmmParamRows(modes, action_dim)) {
    throw std::invalid_argument(
        std::string(who) + ": a parameter column has " + std::to_string(rows) +
        " rows, expected modes (2 action_dim + 1) = " + std::to_string(GmmParamRows(modes, action_dim)) +
        " for " + std::to_string(modes) + " modes and action_dim " + std::to_string(action_dim));
  }
}

}  // namespace

template <class T>
double GmmNegLogLikelihood(const nn::Matrix<T>& params, const nn::Matrix<T>& actions, int modes,
                           double min_std, nn::Matrix<T>* dparams) {
  const int na = static_cast<int>(actions.rows()), K = modes;
  CheckColumn(params.rows(), na, modes, "GmmNegLogLikelihood");
  if (params.cols() != actions.cols()) {
    throw std::invalid_argument("GmmNegLogLikelihood: " + std::to_string(params.cols()) +
                                " parameter columns for " + std::to_string(actions.cols()) + " actions");
  }
  if (dparams != nullptr) dparams->resize(params.rows(), params.cols());
  std::vector<double> log_joint(K), logits(K);
  double total = 0.0;
  for (Eigen::Index c = 0; c < params.cols(); ++c) {
    const auto p = params.col(c);
    for (int k = 0; k < K; ++k) logits[k] = static_cast<double>(p[2 * K * na + k]);
    const double log_norm = LogSumExp(logits);
    for (int k = 0; k < K; ++k) {
      double lp = logits[k] - log_norm;  // log w_k
      for (int d = 0; d < na; ++d) {
        const double mu = std::tanh(static_cast<double>(p[k * na + d]));
        const double sigma = Softplus(static_cast<double>(p[K * na + k * na + d])) + min_std;
        const double u = (static_cast<double>(actions(d, c)) - mu) / sigma;
        lp += -0.5 * u * u - std::log(sigma) - kHalfLog2Pi;
      }
      log_joint[k] = lp;
    }
    const double log_p = LogSumExp(log_joint);
    total -= log_p;
    if (dparams == nullptr) continue;
    auto g = dparams->col(c);
    for (int k = 0; k < K; ++k) {
      const double gamma = std::exp(log_joint[k] - log_p);  // posterior responsibility of component k
      const double w = std::exp(logits[k] - log_norm);
      g[2 * K * na + k] = static_cast<T>(w - gamma);
      for (int d = 0; d < na; ++d) {
        const double m = static_cast<double>(p[k * na + d]), s = static_cast<double>(p[K * na + k * na + d]);
        const double mu = std::tanh(m), sigma = Softplus(s) + min_std;
        const double diff = static_cast<double>(actions(d, c)) - mu;
        // -log p depends on mu and sigma through component k's log-density, weighted by gamma.
        const double dmu = -gamma * diff / (sigma * sigma);
        const double dsigma = gamma * (1.0 / sigma - diff * diff / (sigma * sigma * sigma));
        g[k * na + d] = static_cast<T>(dmu * (1.0 - mu * mu));
        g[K * na + k * na + d] = static_cast<T>(dsigma * Sigmoid(s));
      }
    }
  }
  return total;
}

template <class T>
int GmmMostLikelyComponent(const Eigen::Ref<const nn::Vector<T>>& params, int action_dim, int modes) {
  CheckColumn(params.size(), action_dim, modes, "GmmMostLikelyComponent");
  int best = 0;
  for (int k = 1; k < modes; ++k) {
    if (params[2 * modes * action_dim + k] > params[2 * modes * action_dim + best]) best = k;
  }
  return best;
}

template <class T>
nn::Vector<T> GmmAct(const Eigen::Ref<const nn::Vector<T>>& params, int action_dim, const GmmConfig& config,
                     Rng* rng) {
  const int K = config.modes, na = action_dim;
  CheckColumn(params.size(), na, K, "GmmAct");
  int k = 0;
  if (config.test_action == GmmTestAction::kMode) {
    k = GmmMostLikelyComponent<T>(params, na, K);
  } else {
    if (rng == nullptr)
      throw std::invalid_argument(std::string("GmmAct: test_action '") + EnumName(config.test_action) +
                                  "' needs an Rng");
    std::vector<double> logits(K);
    for (int j = 0; j < K; ++j) logits[j] = static_cast<double>(params[2 * K * na + j]);
    const double log_norm = LogSumExp(logits);
    const double u = rng->Uniform();
    double cdf = 0.0;
    k = K - 1;  // u beyond the rounded total mass
    for (int j = 0; j < K; ++j) {
      cdf += std::exp(logits[j] - log_norm);
      if (u < cdf) {
        k = j;
        break;
      }
    }
  }
  nn::Vector<T> a(na);
  for (int d = 0; d < na; ++d) {
    double v = std::tanh(static_cast<double>(params[k * na + d]));
    if (config.test_action == GmmTestAction::kSample) {
      v += (Softplus(static_cast<double>(params[K * na + k * na + d])) + config.min_std) * rng->Normal();
    }
    a[d] = static_cast<T>(v);
  }
  return a;
}

template double GmmNegLogLikelihood<float>(const nn::Matrix<float>&, const nn::Matrix<float>&, int, double,
                                           nn::Matrix<float>*);
template double GmmNegLogLikelihood<double>(const nn::Matrix<double>&, const nn::Matrix<double>&, int, double,
                                            nn::Matrix<double>*);
template int GmmMostLikelyComponent<float>(const Eigen::Ref<const nn::Vector<float>>&, int, int);
template int GmmMostLikelyComponent<double>(const Eigen::Ref<const nn::Vector<double>>&, int, int);
template nn::Vector<float> GmmAct<float>(const Eigen::Ref<const nn::Vector<float>>&, int, const GmmConfig&,
                                         Rng*);
template nn::Vector<double> GmmAct<double>(const Eigen::Ref<const nn::Vector<double>>&, int, const GmmConfig&,
                                           Rng*);

}  // namespace difftop
