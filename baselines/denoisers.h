#pragma once
/// The noise-prediction networks of Diffusion Policy (baselines/diffusion.h): eps_hat = f(x_t, t, cond)
/// for a noisy action chunk x_t, a diffusion timestep t and the encoded observation window cond, with
/// explicit backward passes (float for training, double for finite-difference tests).
///
///   DenoiserConfig config;                            // kind "mlp" or "unet"
///   auto net = MakeDenoiser<float>(config, /*horizon=*/16, /*action_dim=*/5, /*cond_dim=*/76, &rng);
///   Denoiser<float>::Workspace ws;
///   const Eigen::MatrixXf& eps = net->Forward(x, timesteps, cond, &ws);   // (H na) x B
///   net->Backward(dL_deps, &ws, /*dx=*/nullptr, &dL_dcond, &grad);        // grad: num_parameters()
///
/// Layouts: x and the output are (H na) x B action chunks, time-major (rows k na .. k na + na - 1 = step
/// k; core/dataset.h), which is also the (L, C) time-major layout of core/nn/conv1d.h with L = H, C = na.
/// timesteps: B integers in [0, T). cond: cond_dim x B.
///
/// Conditioning, shared by both kinds (Chi et al.'s ConditionalUnet1D): the timestep goes through the
/// sinusoidal embedding (SinusoidalEmbedding, timestep_embed_dim rows) and the module "time" = Linear
/// (d -> 4 d) -> Mish -> Linear (4 d -> d); the FiLM condition is c = [time(emb(t)); cond]
/// (d + cond_dim rows). Each conditioned layer has its own FiLM generator Mish -> Linear (c -> 2 C)
/// giving [scale; bias] (C each), applied as y = scale .* h + bias, broadcast over the steps of h
/// (Diffusion Policy's cond_predict_scale = true).
///
/// kind "mlp": h_0 = x; for each hidden width w_i: h_{i+1} = act(FiLM_i(Linear_i(h_i), c)); output
///   Linear (w_last -> H na). Modules: "time", "layers.<i>.linear", "layers.<i>.film", "out".
/// kind "unet" (a small ConditionalUnet1D): with down_dims (D_0 .. D_{n-1}), kernel k, G groups:
///   Conv1dBlock(a -> b) = Conv1d(a -> b, k, padding k / 2) -> GroupNorm(G) -> Mish;
///   ResBlock(a -> b)(x, c) = Conv1dBlock(b -> b)(FiLM(Conv1dBlock(a -> b)(x), c)) + Residual(x), Residual =
///     Conv1d(a -> b, 1) when a != b, else the identity;
///   down level i (input channels D_{i-1}, D_{-1} = na): ResBlock(D_{i-1} -> D_i), ResBlock(D_i -> D_i),
///     skip_i = the output, then (except at the last level) Downsample = Conv1d(D_i -> D_i, 3, stride 2,
///     padding 1), halving the length;
///   mid: two ResBlock(D_{n-1} -> D_{n-1});
///   up level j = 0 .. n - 2 (i = n - 1 - j): concatenate skip_i on the channels ([x; skip_i]), ResBlock(
///     2 D_i -> D_{i-1}), ResBlock(D_{i-1} -> D_{i-1}), Upsample = ConvTranspose1d(D_{i-1} -> D_{i-1}, 4,
///     stride 2, padding 1), doubling the length (skip_0 is not used, as in the reference);
///   final: Conv1dBlock(D_0 -> D_0) -> Conv1d(D_0 -> na, 1).
///   The horizon must be divisible by 2^(n - 1). Modules: "time", "down.<i>.<r>.{conv0, film, conv1, res}",
///   "down.<i>.downsample", "mid.<r>...", "up.<j>.<r>...", "up.<j>.upsample", "final".
///
/// Parameters: one flat vector, the modules' in the order they were built (the order above), named
/// "<module>.<layer>.<tensor>" (e.g. "layers.0.film.1.weight"); initialized per core/nn (Kaiming-uniform
/// with the gain of the following activation, zero biases, GroupNorm gains 1).
///
/// Model / workspace split: a denoiser is immutable in Forward / Backward; all scratch lives in the
/// Workspace (one per thread). Backward uses the activations of the last Forward with the same workspace.

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "core/limits.h"
#include "core/nn/layer.h"
#include "core/nn/layers.h"
#include "core/nn/sequential.h"
#include "core/rng.h"
#include "core/yaml_io.h"

namespace difftop {

struct MlpDenoiserConfig {
  std::vector<int> hidden_dims = {256, 256, 256};
  nn::Activation activation = nn::Activation::kMish;
  template <class A>
  void Serialize(A* a) {
    a->Visit("hidden_dims", &hidden_dims, Constraint::Range(1, limits::kMaxLayerWidth));
    a->Visit("activation", &activation);
    a->Require(activation != nn::Activation::kIdentity, "mlp: the activation must be nonlinear (not identity)");
    a->Require(!hidden_dims.empty(), "mlp: hidden_dims needs at least one width");
  }
};

struct UnetDenoiserConfig {
  /// Channels of each level (Diffusion Policy's reference: 256, 512, 1024).
  std::vector<int> down_dims = {64, 128, 256};
  /// Temporal kernel of the Conv1dBlocks (odd).
  int kernel_size = 5;
  /// GroupNorm groups; must divide every down_dims entry.
  int n_groups = 8;
  SourceLocation where;  // of this map in its YAML (for the horizon check made when building)
  template <class A>
  void Serialize(A* a) {
    a->Location(&where);
    a->Visit("down_dims", &down_dims, Constraint::Range(1, limits::kMaxLayerWidth));
    a->Visit("kernel_size", &kernel_size, Constraint::Range(1, 31));
    a->Visit("n_groups", &n_groups, Constraint::Range(1, 1024));
    a->Require(!down_dims.empty(), "unet: down_dims needs at least one level");
    a->Require(kernel_size % 2 == 1, "unet: kernel_size must be odd (the convolutions keep the length)");
    bool divides = true;
    for (int d : down_dims) divides = divides && d % n_groups == 0;
    a->Require(divides,
               "unet: n_groups (" + std::to_string(n_groups) + ") must divide every down_dims entry");
  }
};

/// The denoiser network: a FiLM-conditioned MLP, or a 1-D temporal-conv U-Net with FiLM.
enum class DenoiserKind { kMlp, kUnet };
DIFFTOP_ENUM_NAMES(DenoiserKind, {DenoiserKind::kMlp, "mlp"}, {DenoiserKind::kUnet, "unet"})

struct DenoiserConfig {
  DenoiserKind kind = DenoiserKind::kMlp;
  /// Rows of the sinusoidal timestep embedding and of the "time" module's output (even, >= 4).
  int timestep_embed_dim = 128;
  MlpDenoiserConfig mlp;
  UnetDenoiserConfig unet;
  template <class A>
  void Serialize(A* a) {
    a->Visit("kind", &kind);
    a->Visit("timestep_embed_dim", &timestep_embed_dim, Constraint::Range(4, 4096));
    a->Visit("mlp", &mlp);
    a->Visit("unet", &unet);
    a->Require(timestep_embed_dim % 2 == 0, "timestep_embed_dim must be even (sin and cos halves)");
  }
};

/// Diffusion Policy's SinusoidalPosEmb: for each timestep t (one column), with h = dim / 2 and
/// f_i = exp(-ln(10000) i / (h - 1)): rows 0 .. h - 1 = sin(t f_i), rows h .. 2h - 1 = cos(t f_i).
/// std::invalid_argument unless dim is even and >= 4.
template <class T>
void SinusoidalEmbedding(const std::vector<int>& timesteps, int dim, nn::Matrix<T>* out);
/// The same values, copied from `table`: its column t is timestep t's embedding, computed by
/// SinusoidalEmbedding the first time a timestep beyond the table is asked for (the table grows to it).
/// A negative timestep is computed directly. A training step embeds a batch of timesteps out of a few
/// hundred at most, so the table replaces dim / 2 exp, sin and cos per sample with a copy.
template <class T>
void CachedSinusoidalEmbedding(const std::vector<int>& timesteps, int dim, nn::Matrix<T>* table,
                               nn::Matrix<T>* out);

/// FiLM over time-major sequence columns: h is (L C) x B, scale_bias (2 C) x B = [scale; bias] per sample;
/// y[l, c] = scale[c] h[l, c] + bias[c] (L = 1 for a dense layer).
template <class T>
void FilmForward(const nn::Matrix<T>& h, const nn::Matrix<T>& scale_bias, nn::Index channels,
                 nn::Matrix<T>* y);
/// The adjoint of FilmForward for dL/dy: dh = scale .* dy (if dh), d[scale; bias] = [sum_l h .* dy;
/// sum_l dy] (if dscale_bias).
template <class T>
void FilmBackward(const nn::Matrix<T>& h, const nn::Matrix<T>& scale_bias, const nn::Matrix<T>& dy,
                  nn::Index channels, nn::Matrix<T>* dh, nn::Matrix<T>* dscale_bias);

template <class T>
class Denoiser {
 public:
  using Matrix = nn::Matrix<T>;
  using Vector = nn::Vector<T>;
  /// Per-thread scratch: one workspace per module, stored activations and their adjoints, per-module
  /// gradient buffers.
  struct Workspace {
    std::vector<typename nn::Sequential<T>::Workspace> nets;
    std::vector<Matrix> act, dact;
    std::vector<Vector> grads;
    Matrix temb, c, dc, dtime;
    /// SinusoidalEmbedding's columns of timesteps 0 .. cols - 1, computed once (CachedSinusoidalEmbedding).
    Matrix temb_table;
  };

  virtual ~Denoiser() = default;
  /// "mlp" or "unet".
  virtual std::string kind() const = 0;
  int horizon() const { return horizon_; }
  int action_dim() const { return action_dim_; }
  /// Rows of x and of the output: horizon() * action_dim().
  int sample_dim() const { return horizon_ * action_dim_; }
  int cond_dim() const { return cond_dim_; }
  int timestep_embed_dim() const { return embed_dim_; }

  nn::Index num_parameters() const;
  /// The flat parameter vector (the modules' parameters concatenated in build order).
  Vector parameters() const;
  /// Throws std::invalid_argument on a size mismatch.
  void set_parameters(const Eigen::Ref<const Vector>& theta);
  /// "<module>.<layer>.<tensor>" with offsets into the flat vector.
  std::vector<nn::ParameterTensor> parameter_tensors() const;
  /// One line per module with its parameter count.
  std::string Summary() const;

  /// The denoiser's output for x ((H na) x B), timesteps (B values) and cond (cond_dim x B); valid until the
  /// next Forward with ws. Throws std::invalid_argument when the sizes do not fit.
  const Matrix& Forward(const Matrix& x, const std::vector<int>& timesteps, const Matrix& cond,
                        Workspace* ws) const;
  /// Reverse pass of the last Forward with ws for dy = dL/d(output): writes dL/dx and dL/dcond (each if
  /// not null) and ACCUMULATES dL/dtheta into *grad (num_parameters(), if not null).
  void Backward(const Matrix& dy, Workspace* ws, Matrix* dx, Matrix* dcond, Vector* grad) const;

 protected:
  Denoiser(const DenoiserConfig& config, int horizon, int action_dim, int cond_dim, Rng* rng);
  /// Appends a module (its parameters follow the previous modules'); returns its index.
  int AddModule(const std::string& name, nn::Sequential<T> net);
  const nn::Sequential<T>& module(int i) const { return modules_[i].net; }
  /// Rows of the FiLM condition c = [time; cond].
  int film_dim() const { return embed_dim_ + cond_dim_; }
  /// Indices of stored activations in Workspace::act (and dact); returns the first of n new ones.
  int AddActivations(int n);
  /// Module i's Forward / Backward with its workspace; Backward accumulates into the module's gradient
  /// buffer, which Denoiser::Backward adds to the flat gradient.
  const Matrix& Run(int i, const Matrix& x, Workspace* ws) const;
  void Reverse(int i, const Matrix& dy, Workspace* ws, Matrix* dx) const;

  /// The trunk after the conditioning: output for x given c ((d + cond_dim) x B).
  virtual const Matrix& ForwardTrunk(const Matrix& x, const Matrix& c, Workspace* ws) const = 0;
  /// Its reverse pass: dx (if not null) and dc (always; written, not accumulated).
  virtual void BackwardTrunk(const Matrix& dy, Workspace* ws, Matrix* dx, Matrix* dc) const = 0;

 private:
  struct Module {
    std::string name;
    nn::Sequential<T> net;
  };
  void Prepare(Workspace* ws) const;

  int horizon_, action_dim_, cond_dim_, embed_dim_;
  int time_ = -1;
  int num_activations_ = 0;
  std::vector<Module> modules_;
};

/// The FiLM-conditioned MLP (kind "mlp", see the file comment).
template <class T>
class MlpDenoiser final : public Denoiser<T> {
 public:
  using typename Denoiser<T>::Matrix;
  using typename Denoiser<T>::Workspace;
  MlpDenoiser(const DenoiserConfig& config, int horizon, int action_dim, int cond_dim, Rng* rng);
  std::string kind() const override { return "mlp"; }

 private:
  const Matrix& ForwardTrunk(const Matrix& x, const Matrix& c, Workspace* ws) const override;
  void BackwardTrunk(const Matrix& dy, Workspace* ws, Matrix* dx, Matrix* dc) const override;

  struct Layer {
    int linear, film, act;  // module indices
    int v;                  // activation index of the FiLM output
    int width;
  };
  std::vector<Layer> layers_;
  int out_ = -1;
};

/// The temporal-conv U-Net (kind "unet", see the file comment).
template <class T>
class UnetDenoiser final : public Denoiser<T> {
 public:
  using typename Denoiser<T>::Matrix;
  using typename Denoiser<T>::Workspace;
  /// Throws ConfigError (at config.unet.where) when the horizon is not divisible by 2^(levels - 1).
  UnetDenoiser(const DenoiserConfig& config, int horizon, int action_dim, int cond_dim, Rng* rng);
  std::string kind() const override { return "unet"; }

 private:
  struct ResBlock {
    int conv0, film, conv1, res;  // module indices; res = -1 for the identity
    int channels, length;         // output channels and steps
    int f, out;                   // activation indices: FiLM output, block output
  };
  struct Level {
    ResBlock r0, r1;
    int resample = -1;  // Downsample / Upsample module, -1 if none
    int concat = -1;    // up levels: activation index of [x; skip]
  };
  ResBlock MakeResBlock(const std::string& name, int in_channels, int out_channels, int length, Rng* rng);
  const Matrix& RunBlock(const ResBlock& r, const Matrix& x, const Matrix& c, Workspace* ws) const;
  // *dx = d(block input) (not aliasing dout); adds the FiLM generator's dL/dc into *dc.
  void ReverseBlock(const ResBlock& r, const Matrix& dout, Workspace* ws, Matrix* dx, Matrix* dc) const;
  const Matrix& ForwardTrunk(const Matrix& x, const Matrix& c, Workspace* ws) const override;
  void BackwardTrunk(const Matrix& dy, Workspace* ws, Matrix* dx, Matrix* dc) const override;

  int kernel_ = 5, groups_ = 8;
  std::vector<Level> down_, up_;
  std::vector<ResBlock> mid_;
  int final_ = -1;
  // Workspace::dact indices of the backward pass: two ping-pong adjoints, the block's scratch, and the
  // adjoint of each level's skip connection.
  int g0_ = -1, g1_ = -1, g2_ = -1, df_ = -1, da_ = -1, dsb_ = -1, dres_ = -1, dci_ = -1;
  std::vector<int> dskip_;
};

/// The denoiser of config.kind for chunks of `horizon` actions of `action_dim` values and `cond_dim`
/// observation-feature rows, initialized from rng.
template <class T>
std::unique_ptr<Denoiser<T>> MakeDenoiser(const DenoiserConfig& config, int horizon, int action_dim,
                                          int cond_dim, Rng* rng);

extern template class Denoiser<float>;
extern template class Denoiser<double>;
extern template class MlpDenoiser<float>;
extern template class MlpDenoiser<double>;
extern template class UnetDenoiser<float>;
extern template class UnetDenoiser<double>;

}  // namespace difftop
