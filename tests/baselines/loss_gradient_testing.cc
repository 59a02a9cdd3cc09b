#include "tests/baselines/loss_gradient_testing.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/numdiff.h"
#include "core/rng.h"

namespace difftop::testing {

void ExpectLossGradientMatches(TrainableModel* model, const DemoBatch& batch, uint64_t seed,
                               int random_directions) {
  const nn::Vector<float> theta = model->GetParameters();
  nn::Vector<float> grad = nn::Vector<float>::Zero(theta.size());
  model->Loss(batch, {}, &grad);
  const Eigen::VectorXd g = grad.cast<double>();
  ASSERT_GT(g.norm(), 0.0);
  const double typical = g.norm() / std::sqrt(static_cast<double>(g.size()));
  auto loss = [&](const Eigen::VectorXd& t) {
    model->SetParameters(t.cast<float>());
    return model->Loss(batch, {}, nullptr);
  };
  Rng rng(seed);
  for (int trial = 0; trial <= random_directions; ++trial) {
    Eigen::VectorXd v = g;
    if (trial > 0) {
      for (Eigen::Index i = 0; i < v.size(); ++i) v[i] = rng.Normal();
    }
    v /= v.norm();
    const double fd = numdiff::DirectionalDerivative(loss, theta.cast<double>(), v, {.step = 3e-3});
    model->SetParameters(theta);
    const double analytic = g.dot(v);
    EXPECT_NEAR(analytic, fd, 3e-2 * std::max(std::abs(fd), typical))
        << (trial == 0 ? "along the gradient" : "random direction " + std::to_string(trial));
  }
}

}  // namespace difftop::testing
