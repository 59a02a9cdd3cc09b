#include "policy/trajectory_problem.h"

#include <cmath>
#include <stdexcept>

namespace difftop {

using nn::Index;
using nn::Matrix;
using nn::Vector;

int LatentModelConfig::num_residuals() const {
  if (form == CostForm::kScalarChunk) return 1;
  int n = (horizon + (terminal_cost ? 1 : 0)) * residual_dim;
  if (smoothness_weight > 0.0) n += (horizon - 1) * action_dim;
  if (magnitude_weight > 0.0) n += horizon * action_dim;
  return n;
}

namespace {

double NetworkMacs(const nn::Sequential<float>* f, const nn::Sequential<double>* d) {
  double macs = 0.0;
  const Index n = f ? f->num_layers() : d->num_layers();
  for (Index i = 0; i < n; ++i) {
    const std::string type = f ? f->layer(i).type_name() : d->layer(i).type_name();
    if (type == "Linear") {
      const Index in = f ? f->layer(i).in_rows() : d->layer(i).in_rows();
      const Index out = f ? f->layer(i).out_rows() : d->layer(i).out_rows();
      macs += static_cast<double>(in) * static_cast<double>(out);
    }
  }
  return macs;
}

template <class T>
double Macs(const nn::Sequential<T>& net) {
  if constexpr (std::is_same_v<T, float>) {
    return NetworkMacs(&net, nullptr);
  } else {
    return NetworkMacs(nullptr, &net);
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------
// LatentModel

template <class T>
LatentModel<T>::LatentModel(const LatentModelConfig& config, Rng* rng) : config_(config) {
  const int nz = config.latent_dim, na = config.action_dim, nc = config.cvae_dim;
  if (vector_form()) {
    dynamics_ = nn::MakeMlp<T>(nz + na, nz, config.dynamics, rng);
    cost_ = nn::MakeMlp<T>(nz + na + nc, config.residual_dim, config.cost, rng);
  } else {
    cost_ = nn::MakeMlp<T>(nz + config.num_actions() + nc, 1, config.cost, rng);
  }
  if (config.cost_init_scale != 1.0) {
    // The last Linear layer: the last two tensors (weight, bias); the output activation has none.
    const std::vector<nn::ParameterTensor> tensors = cost_.parameter_tensors();
    for (std::size_t i = tensors.size() - 2; i < tensors.size(); ++i) {
      cost_.mutable_parameters()->segment(tensors[i].offset, tensors[i].size()) *= static_cast<T>(config.cost_init_scale);
    }
  }
  Check();
}

template <class T>
LatentModel<T>::LatentModel(const LatentModelConfig& config, nn::Sequential<T> dynamics, nn::Sequential<T> cost)
    : config_(config), dynamics_(std::move(dynamics)), cost_(std::move(cost)) {
  Check();
}

template <class T>
void LatentModel<T>::Check() const {
  const int nz = config_.latent_dim, na = config_.action_dim, nc = config_.cvae_dim;
  auto expect = [](const char* what, Index got, Index want) {
    if (got != want) {
      throw std::invalid_argument(std::string("LatentModel: ") + what + " is " + std::to_string(got) + ", expected " +
                                  std::to_string(want));
    }
  };
  if (vector_form()) {
    expect("dynamics input", dynamics_.in_rows(), nz + na);
    expect("dynamics output", dynamics_.out_rows(), nz);
    expect("cost input", cost_.in_rows(), nz + na + nc);
    expect("cost output", cost_.out_rows(), config_.residual_dim);
    if (!dynamics_.supports_tangent_backward() || !cost_.supports_tangent_backward()) {
      throw std::invalid_argument("LatentModel: the dynamics and cost networks need TangentBackward (MLP layers)");
    }
  } else {
    expect("scorer input", cost_.in_rows(), nz + config_.num_actions() + nc);
    expect("scorer output", cost_.out_rows(), 1);
  }
}

template <class T>
Vector<T> LatentModel<T>::parameters() const {
  Vector<T> theta(num_parameters());
  theta << dynamics_.parameters(), cost_.parameters();
  return theta;
}

template <class T>
void LatentModel<T>::set_parameters(const Eigen::Ref<const Vector<T>>& theta) {
  if (theta.size() != num_parameters()) {
    throw std::invalid_argument("LatentModel::set_parameters: expected " + std::to_string(num_parameters()) +
                                " values, got " + std::to_string(theta.size()));
  }
  dynamics_.set_parameters(theta.head(dynamics_.num_parameters()));
  cost_.set_parameters(theta.tail(cost_.num_parameters()));
}

template <class T>
double LatentModel<T>::dynamics_macs() const {
  return Macs(dynamics_);
}
template <class T>
double LatentModel<T>::cost_macs() const {
  return Macs(cost_);
}

// ---------------------------------------------------------------------------------------------------------
// TrajectoryResidual

template <class T>
TrajectoryResidual<T>::TrajectoryResidual(const LatentModel<T>* model) : model_(model) {
  const LatentModelConfig& c = model->config();
  const int H = c.horizon;
  dyn_ws_.resize(H);
  cost_ws_.resize(H + 1);
  dyn_dual_ws_.resize(H);
  cost_dual_ws_.resize(H + 1);
  z_.resize(H + 1);
  zdot_.resize(H + 1);
  zb_.resize(H + 1);
  zdb_.resize(H + 1);
  zd_.resize(H + 1);
  z0_ = Vector<T>::Zero(c.latent_dim);
  c_ = Vector<T>::Zero(c.cvae_dim);
  cost_xd_.resize(H + 1);
  dyn_xd_.resize(H);
  cost_in_.resize(c.latent_dim + c.action_dim + c.cvae_dim, 1);
  dyn_in_.resize(c.latent_dim + c.action_dim, 1);
}

template <class T>
void TrajectoryResidual<T>::SetContext(const Vector<T>& z0, const Vector<T>& c) {
  const LatentModelConfig& cfg = model_->config();
  if (z0.size() != cfg.latent_dim || c.size() != cfg.cvae_dim) {
    throw std::invalid_argument("TrajectoryResidual::SetContext: expected z0 of " + std::to_string(cfg.latent_dim) +
                                " and c of " + std::to_string(cfg.cvae_dim) + " values, got " +
                                std::to_string(z0.size()) + " and " + std::to_string(c.size()));
  }
  z0_ = z0;
  c_ = c;
  forward_valid_ = false;
  ++generation_;
}

template <class T>
int TrajectoryResidual<T>::linear_offset() const {
  const LatentModelConfig& c = model_->config();
  return (c.horizon + (c.terminal_cost ? 1 : 0)) * c.residual_dim;
}

template <class T>
void TrajectoryResidual<T>::SetAnchor(const Vector<T>& a_ref) {
  if (a_ref.size() != num_actions()) {
    throw std::invalid_argument("TrajectoryResidual::SetAnchor: expected " + std::to_string(num_actions()) +
                                " actions, got " + std::to_string(a_ref.size()));
  }
  anchor_ = a_ref;
  forward_valid_ = false;
  ++generation_;
}

template <class T>
void TrajectoryResidual<T>::LinearResiduals(const Vector<T>& A, Vector<T>* R, Matrix<T>* J) const {
  const LatentModelConfig& c = model_->config();
  const int na = c.action_dim, H = c.horizon;
  int row = linear_offset();
  if (c.smoothness_weight > 0.0) {
    const T w = static_cast<T>(c.smoothness_weight);
    for (int k = 1; k < H; ++k) {
      R->segment(row, na) = w * (A.segment(k * na, na) - A.segment((k - 1) * na, na));
      if (J != nullptr) {
        for (int i = 0; i < na; ++i) {
          (*J)(row + i, k * na + i) = w;
          (*J)(row + i, (k - 1) * na + i) = -w;
        }
      }
      row += na;
    }
  }
  if (c.magnitude_weight > 0.0) {
    const T w = static_cast<T>(c.magnitude_weight);
    if (c.magnitude_reference == MagnitudeReference::kInit) {
      if (anchor_.size() != A.size()) {
        throw std::logic_error("TrajectoryResidual: magnitude_reference 'init' needs SetAnchor first");
      }
      R->segment(row, H * na) = w * (A - anchor_);
    } else {
      R->segment(row, H * na) = w * A;
    }
    if (J != nullptr) {
      for (int i = 0; i < H * na; ++i) (*J)(row + i, i) = w;
    }
  }
}

template <class T>
bool TrajectoryResidual<T>::Evaluate(const Vector<T>& A, Vector<T>* R, Matrix<T>* J) {
  if (A.size() != num_actions()) {
    throw std::invalid_argument("TrajectoryResidual::Evaluate: expected " + std::to_string(num_actions()) +
                                " actions, got " + std::to_string(A.size()));
  }
  R->resize(num_residuals());
  if (J != nullptr) J->setZero(num_residuals(), num_actions());
  last_a_ = A;
  ++generation_;
  const bool ok = model_->vector_form() ? EvaluateVector(A, R, J) : EvaluateScalar(A, R, J);
  forward_valid_ = true;
  return ok && R->allFinite() && (J == nullptr || J->allFinite());
}

template <class T>
bool TrajectoryResidual<T>::EvaluateVector(const Vector<T>& A, Vector<T>* R, Matrix<T>* J) {
  ForwardVector(A, R);
  if (J != nullptr) TangentVector(J);
  LinearResiduals(A, R, J);
  return true;
}

template <class T>
void TrajectoryResidual<T>::ForwardVector(const Vector<T>& A, Vector<T>* R) {
  const LatentModelConfig& c = model_->config();
  const int H = c.horizon, na = c.action_dim, nz = c.latent_dim, nc = c.cvae_dim, nr = c.residual_dim;
  const nn::Sequential<T>& dyn = model_->dynamics();
  const nn::Sequential<T>& cost = model_->cost();
  flops_ = 0.0;
  // The weights are packed once per parameter version and shared by every product of this evaluation
  // and of the Jacobian pass that follows (TangentVector).
  dyn.EnsurePacked(&dyn_packed_);
  cost.EnsurePacked(&cost_packed_);
  z_[0] = z0_;
  const int steps = H + (c.terminal_cost ? 1 : 0);
  for (int k = 0; k < steps; ++k) {
    const bool terminal = k == H;
    const T scale = static_cast<T>(std::pow(c.gamma, 0.5 * k));
    // Cost residual at step k: f([z_k; a_k; c]) (a_H = 0 for the terminal cost).
    cost_in_.topRows(nz) = z_[k];
    if (terminal) {
      cost_in_.middleRows(nz, na).setZero();
    } else {
      cost_in_.middleRows(nz, na) = A.segment(k * na, na);
    }
    cost_in_.bottomRows(nc) = c_;
    R->segment(k * nr, nr) = scale * cost.Forward(cost_in_, &cost_ws_[k], cost_packed_).col(0);
    flops_ += 2.0 * model_->cost_macs();
    if (terminal || (k == H - 1 && !c.terminal_cost)) continue;
    // Dynamics: z_{k+1} = [z_k +] d([z_k; a_k]).
    dyn_in_.topRows(nz) = z_[k];
    dyn_in_.bottomRows(na) = A.segment(k * na, na);
    z_[k + 1] = dyn.Forward(dyn_in_, &dyn_ws_[k], dyn_packed_);
    if (c.residual_dynamics) z_[k + 1] += z_[k];
    flops_ += 2.0 * model_->dynamics_macs();
  }
}

template <class T>
void TrajectoryResidual<T>::TangentVector(Matrix<T>* J) {
  // Forward mode at the point of the last ForwardVector (its workspaces), with causality: the inputs
  // of step k carry the na * (k + 1) tangent columns of a_0 .. a_k.
  const LatentModelConfig& c = model_->config();
  const int H = c.horizon, na = c.action_dim, nz = c.latent_dim, nc = c.cvae_dim, nr = c.residual_dim;
  const nn::Sequential<T>& dyn = model_->dynamics();
  const nn::Sequential<T>& cost = model_->cost();
  zdot_[0].resize(nz, 0);
  const int steps = H + (c.terminal_cost ? 1 : 0);
  for (int k = 0; k < steps; ++k) {
    const bool terminal = k == H;
    const T scale = static_cast<T>(std::pow(c.gamma, 0.5 * k));
    const int K = na * (terminal ? H : k + 1);
    Matrix<T>& xc = cost_xd_[k];
    xc.setZero(nz + na + nc, K);
    xc.topLeftCorner(nz, zdot_[k].cols()) = zdot_[k];
    if (!terminal) xc.block(nz, na * k, na, na).setIdentity();
    J->block(k * nr, 0, nr, K).noalias() = scale * cost.Tangent(xc, &cost_ws_[k], cost_packed_);
    flops_ += 2.0 * model_->cost_macs() * K;
    if (terminal || (k == H - 1 && !c.terminal_cost)) continue;
    Matrix<T>& xd = dyn_xd_[k];
    xd.setZero(nz + na, K);
    xd.topLeftCorner(nz, zdot_[k].cols()) = zdot_[k];
    xd.block(nz, na * k, na, na).setIdentity();
    zdot_[k + 1] = dyn.Tangent(xd, &dyn_ws_[k], dyn_packed_);
    if (c.residual_dynamics) zdot_[k + 1].leftCols(zdot_[k].cols()) += zdot_[k];
    flops_ += 2.0 * model_->dynamics_macs() * K;
  }
}

template <class T>
bool TrajectoryResidual<T>::JacobianAtLastPoint(Matrix<T>* J) {
  if (!forward_valid_) throw std::logic_error("TrajectoryResidual::JacobianAtLastPoint without a prior Evaluate");
  J->setZero(num_residuals(), num_actions());
  if (model_->vector_form()) {
    TangentVector(J);
    Vector<T> scratch(num_residuals());
    LinearResiduals(last_a_, &scratch, J);
  } else {
    Vector<T> R(1);
    EvaluateScalar(last_a_, &R, J);
  }
  return J->allFinite();
}

template <class T>
bool TrajectoryResidual<T>::EvaluateScalar(const Vector<T>& A, Vector<T>* R, Matrix<T>* J) {
  const LatentModelConfig& c = model_->config();
  const int nz = c.latent_dim, nA = c.num_actions(), nc = c.cvae_dim;
  const nn::Sequential<T>& scorer = model_->cost();
  xin_.resize(nz + nA + nc, 1);
  xin_ << z0_, A, c_;
  const T g = scorer.Forward(xin_, &cost_ws_[0])(0, 0);
  (*R)[0] = static_cast<T>(c.scalar_offset) - g;
  flops_ = 2.0 * model_->cost_macs();
  if (J != nullptr) {
    xdot_.setOnes(1, 1);
    scorer.Backward(xdot_, &cost_ws_[0], &zb_[0], nullptr);  // dG/dx
    J->row(0) = -zb_[0].col(0).segment(nz, nA).transpose();
    flops_ += 4.0 * model_->cost_macs();
  }
  return true;
}

template <class T>
void TrajectoryResidual<T>::TangentBackward(const Vector<T>& A, const Matrix<T>& V, const Matrix<T>& Rbar,
                                            const Matrix<T>& Rdotbar, Matrix<T>* Abar, Matrix<T>* z0bar,
                                            Matrix<T>* cbar, Vector<T>* grad) {
  CheckTangentBackwardArgs(A, V, Rbar, Rdotbar, grad);
  const nn::Sequential<T>& dyn = model_->dynamics();
  const nn::Sequential<T>& cost = model_->cost();
  // Per-network gradient buffers (members: no allocation per call).
  const bool with_grad = grad != nullptr;
  if (with_grad) {
    grad_dyn_.setZero(dyn.num_parameters());
    grad_cost_.setZero(cost.num_parameters());
  }
  Abar->setZero(num_actions(), V.cols());
  Matrix<T> cb = Matrix<T>::Zero(model_->config().cvae_dim, V.cols());
  if (!model_->vector_form()) {
    ScalarTangentBackward(A, V, Rbar, Rdotbar, with_grad, Abar, z0bar, &cb);
  } else {
    VectorForwardTangent(A, V);
    VectorReverse(Rbar, Rdotbar, with_grad, Abar, z0bar, &cb);
    if (Rbar.size() > 0) LinearResidualsBackward(A, Rbar, Abar);
  }
  if (cbar != nullptr) *cbar = cb;
  if (with_grad) {
    grad->head(dyn.num_parameters()) += grad_dyn_;
    grad->tail(cost.num_parameters()) += grad_cost_;
  }
}

template <class T>
void TrajectoryResidual<T>::CheckTangentBackwardArgs(const Vector<T>& A, const Matrix<T>& V, const Matrix<T>& Rbar,
                                                     const Matrix<T>& Rdotbar, const Vector<T>* grad) const {
  const int nA = num_actions(), nR = num_residuals();
  const Index B = V.cols();
  const bool has_rbar = Rbar.size() > 0;
  if (V.rows() != nA || Rdotbar.rows() != nR || Rdotbar.cols() != B ||
      (has_rbar && (Rbar.rows() != nR || Rbar.cols() != B)) || A.size() != nA) {
    throw std::invalid_argument("TrajectoryResidual::TangentBackward: expected A (" + std::to_string(nA) + "), V (" +
                                std::to_string(nA) + " x B), Rbar (empty or " + std::to_string(nR) +
                                " x B) and Rdotbar (" + std::to_string(nR) + " x B)");
  }
  if (grad != nullptr && grad->size() != model_->num_parameters()) {
    throw std::invalid_argument("TrajectoryResidual::TangentBackward: grad must have " +
                                std::to_string(model_->num_parameters()) + " entries");
  }
}

// R = offset - G([z0; A; c]); J V = -dG/dA V.
template <class T>
void TrajectoryResidual<T>::ScalarTangentBackward(const Vector<T>& A, const Matrix<T>& V, const Matrix<T>& Rbar,
                                                  const Matrix<T>& Rdotbar, bool with_grad, Matrix<T>* Abar,
                                                  Matrix<T>* z0bar, Matrix<T>* cb) {
  const LatentModelConfig& c = model_->config();
  const int nz = c.latent_dim, nc = c.cvae_dim, nA = num_actions();
  const Index B = V.cols();
  const nn::Sequential<T>& cost = model_->cost();
  Matrix<T> x(nz + nA + nc, B), xd = Matrix<T>::Zero(nz + nA + nc, B), xbar, xdbar;
  for (Index b = 0; b < B; ++b) x.col(b) << z0_, A, c_;
  xd.middleRows(nz, nA) = V;
  cost.Forward(x, &cost_dual_ws_[0]);
  cost.Tangent(xd, &cost_dual_ws_[0]);
  const Matrix<T> ybar = Rbar.size() > 0 ? Matrix<T>(-Rbar) : Matrix<T>();
  cost.TangentBackward(ybar, -Rdotbar, &cost_dual_ws_[0], &xbar, &xdbar, with_grad ? &grad_cost_ : nullptr);
  *Abar = xbar.middleRows(nz, nA);
  if (z0bar != nullptr) *z0bar = xbar.topRows(nz);
  *cb = xbar.bottomRows(nc);
}

template <class T>
void TrajectoryResidual<T>::VectorForwardTangent(const Vector<T>& A, const Matrix<T>& V) {
  const LatentModelConfig& c = model_->config();
  const int H = c.horizon, na = c.action_dim, nz = c.latent_dim, nc = c.cvae_dim;
  const Index B = V.cols();
  const nn::Sequential<T>& dyn = model_->dynamics();
  const nn::Sequential<T>& cost = model_->cost();
  const int steps = H + (c.terminal_cost ? 1 : 0);
  zb_[0] = z0_.replicate(1, B);
  zd_[0].setZero(nz, B);
  Matrix<T> x, xd;
  for (int k = 0; k < steps; ++k) {
    const bool terminal = k == H;
    x.resize(nz + na + nc, B);
    xd.resize(nz + na + nc, B);
    x.topRows(nz) = zb_[k];
    xd.topRows(nz) = zd_[k];
    if (terminal) {
      x.middleRows(nz, na).setZero();
      xd.middleRows(nz, na).setZero();
    } else {
      x.middleRows(nz, na) = A.segment(k * na, na).replicate(1, B);
      xd.middleRows(nz, na) = V.middleRows(k * na, na);
    }
    x.bottomRows(nc) = c_.replicate(1, B);
    xd.bottomRows(nc).setZero();
    cost.ForwardTangent(x, xd, &cost_dual_ws_[k]);
    if (terminal || (k == H - 1 && !c.terminal_cost)) continue;
    x.resize(nz + na, B);
    xd.resize(nz + na, B);
    x.topRows(nz) = zb_[k];
    x.bottomRows(na) = A.segment(k * na, na).replicate(1, B);
    xd.topRows(nz) = zd_[k];
    xd.bottomRows(na) = V.middleRows(k * na, na);
    const Matrix<T>& y = dyn.ForwardTangent(x, xd, &dyn_dual_ws_[k]);
    zb_[k + 1] = c.residual_dynamics ? Matrix<T>(zb_[k] + y) : y;
    const Matrix<T>& yd = nn::Sequential<T>::output_tangent(dyn_dual_ws_[k]);
    zd_[k + 1] = c.residual_dynamics ? Matrix<T>(zd_[k] + yd) : yd;
  }
}

// zbar / zdbar: the adjoints of z_k and zdot_k, from the last step back to z_0.
template <class T>
void TrajectoryResidual<T>::VectorReverse(const Matrix<T>& Rbar, const Matrix<T>& Rdotbar, bool with_grad,
                                          Matrix<T>* Abar, Matrix<T>* z0bar, Matrix<T>* cb) {
  const LatentModelConfig& c = model_->config();
  const int H = c.horizon, na = c.action_dim, nz = c.latent_dim, nc = c.cvae_dim, nr = c.residual_dim;
  const Index B = Rdotbar.cols();
  const bool has_rbar = Rbar.size() > 0;
  const nn::Sequential<T>& dyn = model_->dynamics();
  const nn::Sequential<T>& cost = model_->cost();
  const int steps = H + (c.terminal_cost ? 1 : 0);
  Matrix<T> zbar = Matrix<T>::Zero(nz, B), zdbar = Matrix<T>::Zero(nz, B);
  Matrix<T> rb, rdb, xbar, xdbar;
  for (int k = steps - 1; k >= 0; --k) {
    const bool terminal = k == H;
    const bool has_dynamics = !terminal && !(k == H - 1 && !c.terminal_cost);
    if (has_dynamics) {
      // z_{k+1} = [z_k +] d([z_k; a_k]): zbar, zdbar currently hold the adjoints of z_{k+1}.
      dyn.TangentBackward(zbar, zdbar, &dyn_dual_ws_[k], &xbar, &xdbar, with_grad ? &grad_dyn_ : nullptr);
      if (c.residual_dynamics) {
        zbar += xbar.topRows(nz);
        zdbar += xdbar.topRows(nz);
      } else {
        zbar = xbar.topRows(nz);
        zdbar = xdbar.topRows(nz);
      }
      Abar->middleRows(k * na, na) += xbar.bottomRows(na);
    } else {
      zbar.setZero();
      zdbar.setZero();
    }
    const T scale = static_cast<T>(std::pow(c.gamma, 0.5 * k));
    rdb = scale * Rdotbar.middleRows(k * nr, nr);
    if (has_rbar) {
      rb = scale * Rbar.middleRows(k * nr, nr);
    } else {
      rb.resize(0, 0);
    }
    cost.TangentBackward(rb, rdb, &cost_dual_ws_[k], &xbar, &xdbar, with_grad ? &grad_cost_ : nullptr);
    zbar += xbar.topRows(nz);
    zdbar += xdbar.topRows(nz);
    if (!terminal) Abar->middleRows(k * na, na) += xbar.middleRows(nz, na);
    *cb += xbar.bottomRows(nc);
  }
  if (z0bar != nullptr) *z0bar = zbar;
}

template <class T>
void TrajectoryResidual<T>::LinearResidualsBackward(const Vector<T>& A, const Matrix<T>& Rbar, Matrix<T>* Abar) const {
  const LatentModelConfig& c = model_->config();
  if (c.smoothness_weight <= 0.0 && c.magnitude_weight <= 0.0) return;
  const int nA = num_actions(), nR = num_residuals();
  Matrix<T> W = Matrix<T>::Zero(nR, nA);
  Vector<T> scratch(nR);
  LinearResiduals(A, &scratch, &W);
  const int off = linear_offset();
  *Abar += W.bottomRows(nR - off).transpose() * Rbar.bottomRows(nR - off);
}

template class LatentModel<float>;
template class LatentModel<double>;
template class TrajectoryResidual<float>;
template class TrajectoryResidual<double>;

}  // namespace difftop
