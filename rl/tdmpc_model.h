#pragma once
/// TD-MPC's networks and losses (Hansen, Wang, Su 2022, "Temporal Difference Learning for Model Predictive
/// Control"), with explicit backward passes. The agent around them (optimizers, target EMA, planning,
/// checkpoints) is rl/tdmpc_agent.h.
///
/// Networks (columns are samples; L = latent_dim(), A = action_dim()):
///   h   encoder: observation -> z (perception/encoders.h: the state MLP or the image CNN; z = [features;
///       proprio], so L = encoder.latent_dim + proprio_dim)
///   d   dynamics: [z; a] -> z'            MLP mlp_dim x 2, ELU
///   R   reward:   [z; a] -> r             MLP mlp_dim x 2, ELU, last layer zero-initialized
///   Q1, Q2:       [z; a] -> q             Linear, LayerNorm, tanh, Linear, ELU, Linear (last zero-init)
///   pi  policy:   z -> tanh(...) in [-1, 1]^A   MLP mlp_dim x 2, ELU
///   target copies of h, Q1, Q2 (EMA of the online ones, kept by the agent)
///
/// Losses on B sequences of H steps (the reference's update):
///   z_0 = h(o_0); z_{t+1} = d(z_t, a_t)
///   L = (1 / H) mean_b sum_t rho^t [ c_c mean_l (z_{t+1} - h_target(o_{t+1}))^2
///                                    + c_r (R(z_t, a_t) - r_t)^2
///                                    + c_v ((Q1(z_t, a_t) - y_t)^2 + (Q2(z_t, a_t) - y_t)^2) ]
///   y_t = r_t + gamma min(Q1_target, Q2_target)(z', pi(z') + noise), z' = h(o_{t+1})  (no gradient)
///   L_pi = sum_{t=0..H} rho^t (-mean_b min(Q1, Q2)(sg(z_t), pi(sg(z_t)) + noise))   (pi's parameters only)
/// noise = min_std * clip(N(0, 1), -noise_clip, noise_clip); actions are clamped to [-1, 1] with a
/// straight-through gradient (the reference's TruncatedNormal). The reference's clamp of each loss at 1e4
/// is not applied.
/// Prioritized replay (a batch with weights, rl/replay_buffer.h): sequence b's terms in L are multiplied by
/// its importance weight w_b (mean_b becomes mean_b w_b [...], as the reference's weighted_loss); L_pi is
/// not weighted. Either way the loss reports each sequence's TD error for its new priority, the
/// reference's priority_loss: sum_t rho^t (|Q1(z_t, a_t) - y_t| + |Q2(z_t, a_t) - y_t|).
///
/// Parameter groups (flat vectors; tensors named "<net>.<layer>.<tensor>"):
///   model  = [encoder, dynamics, reward, q1, q2]  (one optimizer, one gradient-norm clip)
///   pi     = [pi]
///   target = [encoder, q1, q2] of the target copies
///
/// T = float for training, double for the finite-difference tests of ModelLoss and PiLoss.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/nn/sequential.h"
#include "perception/encoders.h"
#include "rl/replay_buffer.h"

namespace difftop {

struct TdmpcConfig {
  /// The observation encoder (kind auto: state -> MLP, rgb -> CNN); latent_dim is its feature width.
  EncoderConfig encoder;
  int mlp_dim = 512;
  int horizon = 5;
  double rho = 0.5;
  double discount = 0.99;
  double consistency_coef = 2.0;
  double reward_coef = 0.5;
  double value_coef = 0.1;
  /// Std of the policy's action noise in TD targets, the pi loss and MPPI's policy rollouts.
  double min_std = 0.05;
  double noise_clip = 0.3;

  template <class Ar>
  void Serialize(Ar* a) {
    a->Visit("encoder", &encoder);
    a->Visit("mlp_dim", &mlp_dim, Constraint::Range(1, limits::kMaxLayerWidth));
    a->Visit("horizon", &horizon, Constraint::Range(1, 100));
    a->Visit("rho", &rho, Constraint::Range(0.0, 1.0));
    a->Visit("discount", &discount, Constraint::Range(0.0, 1.0));
    a->Visit("consistency_coef", &consistency_coef, Constraint::NonNegative());
    a->Visit("reward_coef", &reward_coef, Constraint::NonNegative());
    a->Visit("value_coef", &value_coef, Constraint::NonNegative());
    a->Visit("min_std", &min_std, Constraint::NonNegative());
    a->Visit("noise_clip", &noise_clip, Constraint::NonNegative());
  }
};

/// The model loss's parts (each already weighted by its coefficient, rho^t and 1 / H; total = their sum),
/// and per sequence b the TD error sum_t rho^t (|Q1 - y_t| + |Q2 - y_t|) (B values: the new priorities).
struct TdmpcLosses {
  double consistency = 0.0;
  double reward = 0.0;
  double value = 0.0;
  double total = 0.0;
  Eigen::VectorXd td_error;
};

template <class T>
class TdmpcModel {
 public:
  using Matrix = nn::Matrix<T>;
  using Vector = nn::Vector<T>;
  using Batch = SequenceBatchT<T>;

  /// The targets of ModelLoss, computed without gradient (ComputeTargets).
  struct Targets {
    std::vector<Matrix> z_next;  // H matrices L x B: h_target(o_{t+1})
    std::vector<Matrix> td;      // H matrices 1 x B: y_t
  };

  /// `obs_mode`: "state" or "rgb". Initializes every network (and the targets as copies) from `rng`.
  TdmpcModel(const TdmpcConfig& config, const std::string& obs_mode, const ObsDims& dims, int action_dim,
             Rng* rng);
  TdmpcModel(const TdmpcModel& other);
  TdmpcModel& operator=(const TdmpcModel&) = delete;

  int latent_dim() const { return latent_dim_; }
  int action_dim() const { return action_dim_; }
  const TdmpcConfig& config() const { return config_; }

  Vector model_parameters() const;
  void set_model_parameters(const Vector& theta);
  std::vector<nn::ParameterTensor> model_tensors() const;
  const Vector& pi_parameters() const { return pi_.parameters(); }
  void set_pi_parameters(const Vector& theta) { pi_.set_parameters(theta); }
  std::vector<nn::ParameterTensor> pi_tensors() const;
  /// The online [encoder, q1, q2] (what the target EMA follows) and the target copies of the same.
  Vector target_source_parameters() const;
  Vector target_parameters() const;
  void set_target_parameters(const Vector& theta);
  std::vector<nn::ParameterTensor> target_tensors() const;

  /// The online networks (DiffTOP-RL's return problem reads them: rl/return_residual.h).
  const nn::Sequential<T>& dynamics() const { return dynamics_; }
  const nn::Sequential<T>& reward() const { return reward_; }
  const nn::Sequential<T>& q1() const { return q1_; }
  const nn::Sequential<T>& q2() const { return q2_; }
  const nn::Sequential<T>& pi() const { return pi_; }
  /// Sizes of the encoder's parameters (the first entries of model_parameters()) and of the heads
  /// [dynamics, reward, q1, q2] that follow it.
  nn::Index encoder_num_parameters() const { return encoder_->num_parameters(); }

  /// z = h(obs) (L x B), online encoder; `ctx.training` augments images.
  void Encode(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx, Matrix* z);
  /// Backward of the last Encode: accumulates dL/d(encoder parameters) for dL/dz (L x B, the batch of
  /// that Encode) into *grad (encoder_num_parameters()).
  void EncodeBackward(const Matrix& dL_dz, Vector* grad);
  /// Z_next = d(Z, A), R = R(Z, A).
  void Next(const Matrix& Z, const Matrix& A, Matrix* Z_next, Matrix* R);
  /// pi(Z) + noise, clamped to [-1, 1]; noise: A x N or empty (none).
  void Policy(const Matrix& Z, const Matrix& noise, Matrix* A);
  /// min(Q1, Q2)(Z, A) of the online (target = false) or target critics.
  void MinQ(const Matrix& Z, const Matrix& A, bool target, Matrix* q);
  /// min(Q1, Q2)(Z, A) of the online critics (1 x N) and its gradient with respect to A (A x N; the
  /// smaller critic's, per column), without parameter gradients.
  void MinQActionGradient(const Matrix& Z, const Matrix& A, Matrix* q, Matrix* dq_da);
  /// std * clip(N(0, 1), -noise_clip, noise_clip), A x N (std: config().min_std in the losses).
  Matrix DrawNoise(int n, double std, Rng* rng) const;

  /// The targets of `batch` (pi noise and image augmentation from `rng`).
  void ComputeTargets(const Batch& batch, Rng* rng, Targets* out);
  /// An extra loss on z_0 = h(o_0): called with z_0 (L x B) after the forward pass, it writes dL_extra/dz_0
  /// (L x B), which the backward pass adds into the encoder's gradient (DiffTOP-RL's policy-gradient
  /// loss through the solver starts from the same z_0).
  using Z0Adjoint = std::function<void(const Matrix& z0, Matrix* dz0)>;
  /// L (see the file comment) for fixed targets; accumulates dL/d(model parameters) into *grad (if not
  /// null; size model_parameters().size()). `zs` (if not null) receives z_0..z_H (L x B each).
  /// `rng` augments images (nullptr: no augmentation). `z0_adjoint` (if set, and grad is not null) adds
  /// its dL/dz_0 to the encoder's backward pass.
  TdmpcLosses ModelLoss(const Batch& batch, const Targets& targets, Rng* rng, Vector* grad,
                        std::vector<Matrix>* zs, const Z0Adjoint& z0_adjoint = nullptr);
  /// L_pi = -sum_n weight_n min(Q1, Q2)(z_n, pi(z_n) + noise_n) for latent columns Z (L x N), weights
  /// (1 x N) and noise (A x N); accumulates dL_pi/d(pi parameters) into *grad (if not null).
  double PiLoss(const Matrix& Z, const Matrix& weights, const Matrix& noise, Vector* grad);

 private:
  void BuildHeads(Rng* rng);
  Matrix Concat(const Matrix& Z, const Matrix& A) const;
  // ModelLoss's step terms with sequence b weighted by weights(0, b): adds to the losses, writes the
  // adjoints of z_{t+1}, r_t, Q1 and Q2 (w: rho^t / (H B); dc, er, e1, e2: the step's errors).
  void WeightedTerms(double w, const Matrix& dc, const Matrix& er, const Matrix& e1, const Matrix& e2,
                     const Matrix& weights, TdmpcLosses* loss, Matrix* dz, Matrix* dr, Matrix* dq1,
                     Matrix* dq2) const;
  // Backward of ModelLoss's unrolled forward; writes the per-network gradients.
  void UnrollBackward(const Batch& batch, std::vector<Matrix>* dz_cons, const std::vector<Matrix>& dr,
                      const std::vector<Matrix>& dq1, const std::vector<Matrix>& dq2, const Matrix* dz0_extra,
                      Vector* grad);

  TdmpcConfig config_;
  std::string obs_mode_;
  ObsDims dims_;
  int action_dim_;
  int latent_dim_ = 0;
  std::unique_ptr<Encoder<T>> encoder_, target_encoder_;
  nn::Sequential<T> dynamics_, reward_, q1_, q2_, pi_, target_q1_, target_q2_;

  // Scratch (model / workspace split: the workspaces of the unrolled horizon, reused every update).
  typename Encoder<T>::Workspace enc_ws_, enc_eval_ws_;
  std::vector<typename nn::Sequential<T>::Workspace> dyn_ws_, rew_ws_, q1_ws_, q2_ws_;
  typename nn::Sequential<T>::Workspace eval_ws_[5], pi_ws_, piq_ws_[2];  // eval: pi, dyn, rew, q1, q2
  std::vector<Matrix> x_, z_;
};

extern template class TdmpcModel<float>;
extern template class TdmpcModel<double>;

}  // namespace difftop
