#include "rl/return_residual.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace difftop {

template <class T>
ReturnResidual<T>::ReturnResidual(const ReturnNetworks<T>& nets, int horizon, double discount,
                                  const ReturnResidualConfig& config)
    : nets_(nets),
      horizon_(horizon),
      nz_(nets.latent_dim),
      na_(nets.action_dim),
      discount_(discount),
      config_(config) {
  if (!nets.dynamics || !nets.reward || !nets.q1 || !nets.q2 || !nets.pi) {
    throw std::invalid_argument("ReturnResidual: every network (dynamics, reward, q1, q2, pi) is needed");
  }
  if (horizon < 1) throw std::invalid_argument("ReturnResidual: horizon must be >= 1");
  CheckValid(config_, "ReturnResidual");
  const int in = nz_ + na_;
  auto expect = [](const char* what, nn::Index got, nn::Index want) {
    if (got != want) {
      throw std::invalid_argument(std::string("ReturnResidual: ") + what + " is " + std::to_string(got) +
                                  ", expected " + std::to_string(want));
    }
  };
  expect("dynamics input", nets.dynamics->in_rows(), in);
  expect("dynamics output", nets.dynamics->out_rows(), nz_);
  for (const nn::Sequential<T>* head : {nets.reward, nets.q1, nets.q2}) {
    expect("reward / critic input", head->in_rows(), in);
    expect("reward / critic output", head->out_rows(), 1);
  }
  expect("policy input", nets.pi->in_rows(), nz_);
  expect("policy output", nets.pi->out_rows(), na_);
  // The floors, once: the config's, or one control step's reward bound and its discounted sum.
  reward_floor_ = config.reward_offset.value_or(1.0);
  value_floor_ = config.value_offset.value_or(discount < 1.0 ? reward_floor_ / (1.0 - discount)
                                                             : reward_floor_ * (horizon + 1));
  c_r_ = reward_floor_;
  c_v_ = value_floor_;
  z0_ = Vec::Zero(nz_);
  dyn_ws_.resize(horizon);
  rew_ws_.resize(horizon);
  dyn_dual_.resize(horizon);
  rew_dual_.resize(horizon);
  z_.resize(horizon + 1);
  zdot_.resize(horizon + 1);
  zb_.resize(horizon + 1);
  zdb_.resize(horizon + 1);
  ydot_.resize(horizon + 1);
  y_ = Vec::Zero(horizon + 1);
}

template <class T>
nn::Index ReturnResidual<T>::num_parameters() const {
  return nets_.dynamics->num_parameters() + nets_.reward->num_parameters() + nets_.q1->num_parameters() +
         nets_.q2->num_parameters() + nets_.pi->num_parameters();
}

template <class T>
void ReturnResidual<T>::SetContext(const Vec& z0, const Vec& c) {
  if (z0.size() != nz_ || c.size() != 0) {
    throw std::invalid_argument("ReturnResidual::SetContext: expected z0 of " + std::to_string(nz_) +
                                " values and no c, got " + std::to_string(z0.size()) + " and " +
                                std::to_string(c.size()));
  }
  z0_ = z0;
  forward_valid_ = false;
  ++generation_;
}

template <class T>
void ReturnResidual<T>::SetAnchor(const Vec& A_init) {
  if (A_init.size() != num_actions()) {
    throw std::invalid_argument("ReturnResidual::SetAnchor: expected " + std::to_string(num_actions()) +
                                " actions, got " + std::to_string(A_init.size()));
  }
  c_r_ = reward_floor_;
  c_v_ = value_floor_;
  if (Forward(A_init)) {
    for (int k = 0; k < horizon_; ++k)
      c_r_ = std::max(c_r_, static_cast<double>(y_[k]) + config_.offset_margin);
    c_v_ = std::max(c_v_, static_cast<double>(y_[horizon_]) + config_.offset_margin);
  }
  forward_valid_ = false;
  ++generation_;
}

template <class T>
void ReturnResidual<T>::SetOffsets(double reward_offset, double value_offset) {
  c_r_ = reward_offset;
  c_v_ = value_offset;
  forward_valid_ = false;
  ++generation_;
}

template <class T>
bool ReturnResidual<T>::Forward(const Vec& A) {
  if (A.size() != num_actions()) {
    throw std::invalid_argument("ReturnResidual: expected " + std::to_string(num_actions()) +
                                " actions, got " + std::to_string(A.size()));
  }
  z_[0] = z0_;
  x_.resize(nz_ + na_, 1);
  for (int k = 0; k < horizon_; ++k) {
    x_.topRows(nz_) = z_[k];
    x_.bottomRows(na_) = A.segment(k * na_, na_);
    y_[k] = nets_.reward->Forward(x_, &rew_ws_[k])(0, 0);
    z_[k + 1] = nets_.dynamics->Forward(x_, &dyn_ws_[k]);
  }
  p_ = nets_.pi->Forward(z_[horizon_], &pi_ws_);
  xq_.resize(nz_ + na_, 1);
  xq_.topRows(nz_) = z_[horizon_];
  xq_.bottomRows(na_) = p_;
  const T q1 = nets_.q1->Forward(xq_, &q_ws_[0])(0, 0);
  const T q2 = nets_.q2->Forward(xq_, &q_ws_[1])(0, 0);
  use_q1_ = q1 <= q2;
  y_[horizon_] = use_q1_ ? q1 : q2;
  return y_.allFinite() && z_[horizon_].allFinite();
}

template <class T>
bool ReturnResidual<T>::Evaluate(const Vec& A, Vec* R, Mat* J) {
  ++generation_;
  last_a_ = A;
  forward_valid_ = false;
  if (!Forward(A)) return false;
  forward_valid_ = true;
  R->resize(num_residuals());
  for (int k = 0; k <= horizon_; ++k) {
    const double gap = static_cast<double>(Offset(k)) - static_cast<double>(y_[k]);
    if (!(gap > 0.0)) return false;  // at or above the offset: no real residual
    (*R)[k] = Scale(k) * static_cast<T>(std::sqrt(2.0 * gap));
  }
  if (J != nullptr) Tangent(J);
  return R->allFinite() && (J == nullptr || J->allFinite());
}

template <class T>
bool ReturnResidual<T>::JacobianAtLastPoint(Mat* J) {
  if (!forward_valid_) throw std::logic_error("ReturnResidual::JacobianAtLastPoint without a prior Evaluate");
  Tangent(J);
  return J->allFinite();
}

// Forward mode at the last Forward's point, with causality: step k's inputs carry the na (k + 1) tangent
// columns of a_0 .. a_k. dr_k = -s_k dy_k / u_k with u_k = sqrt(2 (c - y_k)).
template <class T>
void ReturnResidual<T>::Tangent(Mat* J) {
  const int nA = num_actions();
  J->setZero(num_residuals(), nA);
  zdot_[0].setZero(nz_, 0);
  for (int k = 0; k < horizon_; ++k) {
    const int K = na_ * (k + 1);
    xdot_.setZero(nz_ + na_, K);
    xdot_.topLeftCorner(nz_, zdot_[k].cols()) = zdot_[k];
    xdot_.block(nz_, na_ * k, na_, na_).setIdentity();
    const T u =
        static_cast<T>(std::sqrt(2.0 * (static_cast<double>(Offset(k)) - static_cast<double>(y_[k]))));
    J->block(k, 0, 1, K) = (-Scale(k) / u) * nets_.reward->Tangent(xdot_, &rew_ws_[k]);
    zdot_[k + 1] = nets_.dynamics->Tangent(xdot_, &dyn_ws_[k]);
  }
  const Mat& pdot = nets_.pi->Tangent(zdot_[horizon_], &pi_ws_);
  xdot_.resize(nz_ + na_, nA);
  xdot_.topRows(nz_) = zdot_[horizon_];
  xdot_.bottomRows(na_) = pdot;
  const T u = static_cast<T>(std::sqrt(2.0 * (c_v_ - static_cast<double>(y_[horizon_]))));
  J->row(horizon_) = (-Scale(horizon_) / u) * SelectedQ().Tangent(xdot_, &q_ws_[use_q1_ ? 0 : 1]);
}

template <class T>
void ReturnResidual<T>::DualForward(const Vec& A, const Mat& V) {
  const nn::Index B = V.cols();
  zb_[0] = z0_.replicate(1, B);
  zdb_[0].setZero(nz_, B);
  Mat x(nz_ + na_, B), xd(nz_ + na_, B);
  for (int k = 0; k < horizon_; ++k) {
    x.topRows(nz_) = zb_[k];
    x.bottomRows(na_) = A.segment(k * na_, na_).replicate(1, B);
    xd.topRows(nz_) = zdb_[k];
    xd.bottomRows(na_) = V.middleRows(k * na_, na_);
    nets_.reward->ForwardTangent(x, xd, &rew_dual_[k]);
    ydot_[k] = nn::Sequential<T>::output_tangent(rew_dual_[k]);
    zb_[k + 1] = nets_.dynamics->ForwardTangent(x, xd, &dyn_dual_[k]);
    zdb_[k + 1] = nn::Sequential<T>::output_tangent(dyn_dual_[k]);
  }
  const Mat p = nets_.pi->ForwardTangent(zb_[horizon_], zdb_[horizon_], &pi_dual_);
  x.topRows(nz_) = zb_[horizon_];
  x.bottomRows(na_) = p;
  xd.topRows(nz_) = zdb_[horizon_];
  xd.bottomRows(na_) = nn::Sequential<T>::output_tangent(pi_dual_);
  SelectedQ().ForwardTangent(x, xd, &q_dual_);
  ydot_[horizon_] = nn::Sequential<T>::output_tangent(q_dual_);
}

// For r = s phi(y), phi(y) = sqrt(2 (c - y)): rdot = s phi'(y) ydot, so
// ybar = s phi'(y) rbar + s phi''(y) ydot rdotbar and ydotbar = s phi'(y) rdotbar, with phi' = -1 / phi and
// phi'' = -1 / phi^3.
template <class T>
void ReturnResidual<T>::DualReverse(const Mat& Rbar, const Mat& Rdotbar, bool with_grad, Mat* Abar,
                                    Mat* z0bar) {
  const nn::Index B = Rdotbar.cols();
  const bool has_rbar = Rbar.size() > 0;
  Mat ybar(1, B), ydbar(1, B);
  auto adjoints = [&](int k) {
    const T phi =
        static_cast<T>(std::sqrt(2.0 * (static_cast<double>(Offset(k)) - static_cast<double>(y_[k]))));
    const T d1 = -Scale(k) / phi, d2 = -Scale(k) / (phi * phi * phi);
    ydbar = d1 * Rdotbar.row(k);
    ybar = d2 * ydot_[k].cwiseProduct(Rdotbar.row(k));
    if (has_rbar) ybar += d1 * Rbar.row(k);
  };
  Mat xbar, xdbar, zbar, zdbar, pbar, pdbar;
  adjoints(horizon_);
  SelectedQ().TangentBackward(ybar, ydbar, &q_dual_, &xbar, &xdbar,
                              with_grad ? (use_q1_ ? &g_q1_ : &g_q2_) : nullptr);
  zbar = xbar.topRows(nz_);
  zdbar = xdbar.topRows(nz_);
  const Mat abar = xbar.bottomRows(na_), adbar = xdbar.bottomRows(na_);
  nets_.pi->TangentBackward(abar, adbar, &pi_dual_, &pbar, &pdbar, with_grad ? &g_pi_ : nullptr);
  zbar += pbar;
  zdbar += pdbar;
  for (int k = horizon_ - 1; k >= 0; --k) {
    // zbar, zdbar: the adjoints of z_{k+1} and its tangent.
    nets_.dynamics->TangentBackward(zbar, zdbar, &dyn_dual_[k], &xbar, &xdbar, with_grad ? &g_dyn_ : nullptr);
    zbar = xbar.topRows(nz_);
    zdbar = xdbar.topRows(nz_);
    Abar->middleRows(k * na_, na_) += xbar.bottomRows(na_);
    adjoints(k);
    nets_.reward->TangentBackward(ybar, ydbar, &rew_dual_[k], &xbar, &xdbar, with_grad ? &g_rew_ : nullptr);
    zbar += xbar.topRows(nz_);
    zdbar += xdbar.topRows(nz_);
    Abar->middleRows(k * na_, na_) += xbar.bottomRows(na_);
  }
  if (z0bar != nullptr) *z0bar = zbar;
}

template <class T>
void ReturnResidual<T>::TangentBackward(const Vec& A, const Mat& V, const Mat& Rbar, const Mat& Rdotbar,
                                        Mat* Abar, Mat* z0bar, Mat* cbar, Vec* grad) {
  const int nA = num_actions(), nR = num_residuals();
  const nn::Index B = V.cols();
  if (A.size() != nA || V.rows() != nA || Rdotbar.rows() != nR || Rdotbar.cols() != B ||
      (Rbar.size() > 0 && (Rbar.rows() != nR || Rbar.cols() != B))) {
    throw std::invalid_argument("ReturnResidual::TangentBackward: expected A (" + std::to_string(nA) +
                                "), V (" + std::to_string(nA) + " x B), Rbar (empty or " +
                                std::to_string(nR) + " x B) and Rdotbar (" + std::to_string(nR) + " x B)");
  }
  if (grad != nullptr && grad->size() != num_parameters()) {
    throw std::invalid_argument("ReturnResidual::TangentBackward: grad must have " +
                                std::to_string(num_parameters()) + " entries");
  }
  // The primal values (rewards, value, the critic's branch) at A; this is also the last point now.
  ++generation_;
  last_a_ = A;
  forward_valid_ = Forward(A);
  const bool with_grad = grad != nullptr;
  if (with_grad) {
    g_dyn_.setZero(nets_.dynamics->num_parameters());
    g_rew_.setZero(nets_.reward->num_parameters());
    g_q1_.setZero(nets_.q1->num_parameters());
    g_q2_.setZero(nets_.q2->num_parameters());
    g_pi_.setZero(nets_.pi->num_parameters());
  }
  Abar->setZero(nA, B);
  DualForward(A, V);
  DualReverse(Rbar, Rdotbar, with_grad, Abar, z0bar);
  if (cbar != nullptr) cbar->setZero(0, B);
  if (with_grad) {
    nn::Index o = 0;
    for (const Vec* g : {&g_dyn_, &g_rew_, &g_q1_, &g_q2_, &g_pi_}) {
      grad->segment(o, g->size()) += *g;
      o += g->size();
    }
  }
}

template <class T>
double ReturnResidual<T>::Return(const Vec& A) {
  ++generation_;
  forward_valid_ = false;
  if (!Forward(A)) return std::numeric_limits<double>::quiet_NaN();
  double g = 0.0, scale = 1.0;
  for (int k = 0; k <= horizon_; ++k, scale *= discount_) g += scale * static_cast<double>(y_[k]);
  return g;
}

template <class T>
typename ReturnResidual<T>::Vec ReturnResidual<T>::PolicyRollout() {
  ++generation_;
  forward_valid_ = false;
  Vec A(num_actions());
  Mat z = z0_;
  x_.resize(nz_ + na_, 1);
  for (int k = 0; k < horizon_; ++k) {
    const Mat& a = nets_.pi->Forward(z, &pi_ws_);
    A.segment(k * na_, na_) = a.col(0);
    x_.topRows(nz_) = z;
    x_.bottomRows(na_) = a;
    z = nets_.dynamics->Forward(x_, &dyn_ws_[k]);
  }
  return A;
}

template class ReturnResidual<float>;
template class ReturnResidual<double>;

}  // namespace difftop
