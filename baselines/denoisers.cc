#include "baselines/denoisers.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "core/errors.h"
#include "core/nn/conv1d.h"
#include "core/nn/group_norm.h"

namespace difftop {

using nn::Index;

template <class T>
void SinusoidalEmbedding(const std::vector<int>& timesteps, int dim, nn::Matrix<T>* out) {
  if (dim < 4 || dim % 2 != 0) {
    throw std::invalid_argument("SinusoidalEmbedding: dim must be even and >= 4, got " + std::to_string(dim));
  }
  const int half = dim / 2;
  const double scale = std::log(10000.0) / (half - 1);
  out->resize(dim, static_cast<Index>(timesteps.size()));
  for (std::size_t b = 0; b < timesteps.size(); ++b) {
    for (int i = 0; i < half; ++i) {
      const double arg = timesteps[b] * std::exp(-scale * i);
      (*out)(i, b) = static_cast<T>(std::sin(arg));
      (*out)(half + i, b) = static_cast<T>(std::cos(arg));
    }
  }
}

template <class T>
void CachedSinusoidalEmbedding(const std::vector<int>& timesteps, int dim, nn::Matrix<T>* table,
                               nn::Matrix<T>* out) {
  int max_t = -1;
  bool negative = false;
  for (int t : timesteps) {
    max_t = std::max(max_t, t);
    negative = negative || t < 0;
  }
  if (negative || dim < 4 || dim % 2 != 0) {  // computed directly (and a bad dim refused there)
    SinusoidalEmbedding(timesteps, dim, out);
    return;
  }
  if (table->rows() != dim) table->resize(dim, 0);
  if (max_t >= table->cols()) {
    std::vector<int> all(static_cast<std::size_t>(max_t) + 1);
    for (int t = 0; t <= max_t; ++t) all[t] = t;
    SinusoidalEmbedding(all, dim, table);
  }
  out->resize(dim, static_cast<Index>(timesteps.size()));
  for (std::size_t b = 0; b < timesteps.size(); ++b) out->col(static_cast<Index>(b)) = table->col(timesteps[b]);
}

template <class T>
void FilmForward(const nn::Matrix<T>& h, const nn::Matrix<T>& scale_bias, Index channels, nn::Matrix<T>* y) {
  if (h.rows() % channels != 0 || scale_bias.rows() != 2 * channels || scale_bias.cols() != h.cols()) {
    throw std::invalid_argument("FilmForward: h (" + std::to_string(h.rows()) + " rows) and scale_bias (" +
                                std::to_string(scale_bias.rows()) + " rows) do not fit " +
                                std::to_string(channels) + " channels");
  }
  const Index steps = h.rows() / channels;
  y->resize(h.rows(), h.cols());
  for (Index b = 0; b < h.cols(); ++b) {
    const Eigen::Map<const nn::Matrix<T>> hb(h.col(b).data(), channels, steps);
    Eigen::Map<nn::Matrix<T>> yb(y->col(b).data(), channels, steps);
    yb = (hb.array().colwise() * scale_bias.col(b).head(channels).array()).colwise() +
         scale_bias.col(b).tail(channels).array();
  }
}

template <class T>
void FilmBackward(const nn::Matrix<T>& h, const nn::Matrix<T>& scale_bias, const nn::Matrix<T>& dy,
                  Index channels, nn::Matrix<T>* dh, nn::Matrix<T>* dscale_bias) {
  const Index steps = h.rows() / channels;
  if (dh != nullptr) dh->resize(h.rows(), h.cols());
  if (dscale_bias != nullptr) dscale_bias->resize(2 * channels, h.cols());
  for (Index b = 0; b < h.cols(); ++b) {
    const Eigen::Map<const nn::Matrix<T>> hb(h.col(b).data(), channels, steps);
    const Eigen::Map<const nn::Matrix<T>> dyb(dy.col(b).data(), channels, steps);
    if (dh != nullptr) {
      Eigen::Map<nn::Matrix<T>>(dh->col(b).data(), channels, steps) =
          dyb.array().colwise() * scale_bias.col(b).head(channels).array();
    }
    if (dscale_bias != nullptr) {
      dscale_bias->col(b).head(channels) = (hb.array() * dyb.array()).rowwise().sum().matrix();
      dscale_bias->col(b).tail(channels) = dyb.rowwise().sum();
    }
  }
}

namespace {

// [a; b] on the channels of time-major sequences: a (L Ca) x B, b (L Cb) x B -> (L (Ca + Cb)) x B.
template <class T>
void ConcatChannels(const nn::Matrix<T>& a, Index ca, const nn::Matrix<T>& b, Index cb, Index steps,
                    nn::Matrix<T>* out) {
  out->resize((ca + cb) * steps, a.cols());
  for (Index j = 0; j < a.cols(); ++j) {
    Eigen::Map<nn::Matrix<T>> o(out->col(j).data(), ca + cb, steps);
    o.topRows(ca) = Eigen::Map<const nn::Matrix<T>>(a.col(j).data(), ca, steps);
    o.bottomRows(cb) = Eigen::Map<const nn::Matrix<T>>(b.col(j).data(), cb, steps);
  }
}

// The adjoint: splits d (L (Ca + Cb)) x B into da and db.
template <class T>
void SplitChannels(const nn::Matrix<T>& d, Index ca, Index cb, Index steps, nn::Matrix<T>* da,
                   nn::Matrix<T>* db) {
  da->resize(ca * steps, d.cols());
  db->resize(cb * steps, d.cols());
  for (Index j = 0; j < d.cols(); ++j) {
    const Eigen::Map<const nn::Matrix<T>> s(d.col(j).data(), ca + cb, steps);
    Eigen::Map<nn::Matrix<T>>(da->col(j).data(), ca, steps) = s.topRows(ca);
    Eigen::Map<nn::Matrix<T>>(db->col(j).data(), cb, steps) = s.bottomRows(cb);
  }
}

template <class T>
nn::Sequential<T> FilmGenerator(Index film_dim, Index channels, Rng* rng) {
  nn::Sequential<T> net;
  net.Add(std::make_unique<nn::ActivationLayer<T>>(nn::Activation::kMish, film_dim), rng);
  net.Add(std::make_unique<nn::Linear<T>>(film_dim, 2 * channels,
                                          nn::InitSpec{nn::InitScheme::kKaimingUniform, 1.0}),
          rng);
  return net;
}

// Conv1d(a -> b, k, padding k / 2) -> GroupNorm(groups) -> Mish over `length` steps.
template <class T>
void AddConvBlock(nn::Sequential<T>* net, Index in, Index out, Index length, Index kernel, Index groups,
                  Rng* rng) {
  const nn::InitSpec init{nn::InitScheme::kKaimingUniform, nn::InitGain(nn::Activation::kMish)};
  net->Add(std::make_unique<nn::Conv1d<T>>(nn::Conv1dShape{in, out, length, kernel, 1, kernel / 2}, init),
           rng);
  net->Add(std::make_unique<nn::GroupNorm<T>>(groups, out, length), rng);
  net->Add(std::make_unique<nn::ActivationLayer<T>>(nn::Activation::kMish, out * length), rng);
}

}  // namespace

// ---------------------------------------------------------------------------------------------------
// Denoiser

template <class T>
Denoiser<T>::Denoiser(const DenoiserConfig& config, int horizon, int action_dim, int cond_dim, Rng* rng)
    : horizon_(horizon), action_dim_(action_dim), cond_dim_(cond_dim), embed_dim_(config.timestep_embed_dim) {
  if (horizon < 1 || action_dim < 1 || cond_dim < 0) {
    throw std::invalid_argument("Denoiser: horizon and action_dim must be positive, cond_dim >= 0");
  }
  if (embed_dim_ < 4 || embed_dim_ % 2 != 0) {
    throw std::invalid_argument("Denoiser: timestep_embed_dim must be even and >= 4");
  }
  time_ = AddModule("time", nn::MakeMlp<T>({embed_dim_, 4 * embed_dim_, embed_dim_}, nn::Activation::kMish,
                                           false, nn::Activation::kIdentity, rng));
}

template <class T>
int Denoiser<T>::AddModule(const std::string& name, nn::Sequential<T> net) {
  modules_.push_back({name, std::move(net)});
  return static_cast<int>(modules_.size()) - 1;
}

template <class T>
int Denoiser<T>::AddActivations(int n) {
  const int first = num_activations_;
  num_activations_ += n;
  return first;
}

template <class T>
Index Denoiser<T>::num_parameters() const {
  Index n = 0;
  for (const Module& m : modules_) n += m.net.num_parameters();
  return n;
}

template <class T>
typename Denoiser<T>::Vector Denoiser<T>::parameters() const {
  Vector theta(num_parameters());
  Index offset = 0;
  for (const Module& m : modules_) {
    theta.segment(offset, m.net.num_parameters()) = m.net.parameters();
    offset += m.net.num_parameters();
  }
  return theta;
}

template <class T>
void Denoiser<T>::set_parameters(const Eigen::Ref<const Vector>& theta) {
  if (theta.size() != num_parameters()) {
    throw std::invalid_argument("Denoiser::set_parameters: expected " + std::to_string(num_parameters()) +
                                " values, got " + std::to_string(theta.size()));
  }
  Index offset = 0;
  for (Module& m : modules_) {
    m.net.mutable_parameters()->noalias() = theta.segment(offset, m.net.num_parameters());
    offset += m.net.num_parameters();
  }
}

template <class T>
std::vector<nn::ParameterTensor> Denoiser<T>::parameter_tensors() const {
  std::vector<nn::ParameterTensor> out;
  Index offset = 0;
  for (const Module& m : modules_) {
    for (nn::ParameterTensor t : m.net.parameter_tensors()) {
      t.name = m.name + "." + t.name;
      t.offset += offset;
      out.push_back(std::move(t));
    }
    offset += m.net.num_parameters();
  }
  return out;
}

template <class T>
std::string Denoiser<T>::Summary() const {
  std::ostringstream s;
  for (const Module& m : modules_) s << m.name << ": " << m.net.num_parameters() << " parameters\n";
  s << "total: " << num_parameters() << " parameters\n";
  return s.str();
}

template <class T>
void Denoiser<T>::Prepare(Workspace* ws) const {
  if (ws->nets.size() != modules_.size()) {
    ws->nets.clear();
    ws->nets.resize(modules_.size());
    ws->grads.assign(modules_.size(), Vector());
  }
  if (static_cast<int>(ws->act.size()) != num_activations_) {
    ws->act.resize(num_activations_);
    ws->dact.resize(num_activations_);
  }
}

template <class T>
const typename Denoiser<T>::Matrix& Denoiser<T>::Run(int i, const Matrix& x, Workspace* ws) const {
  return modules_[i].net.Forward(x, &ws->nets[i]);
}

template <class T>
void Denoiser<T>::Reverse(int i, const Matrix& dy, Workspace* ws, Matrix* dx) const {
  modules_[i].net.Backward(dy, &ws->nets[i], dx, &ws->grads[i]);
}

template <class T>
const typename Denoiser<T>::Matrix& Denoiser<T>::Forward(const Matrix& x, const std::vector<int>& timesteps,
                                                         const Matrix& cond, Workspace* ws) const {
  if (x.rows() != sample_dim() || cond.rows() != cond_dim_ || cond.cols() != x.cols() ||
      static_cast<Index>(timesteps.size()) != x.cols()) {
    throw std::invalid_argument("Denoiser::Forward: expected x " + std::to_string(sample_dim()) +
                                " x B, cond " + std::to_string(cond_dim_) + " x B and B timesteps; got x " +
                                std::to_string(x.rows()) + " x " + std::to_string(x.cols()) + ", cond " +
                                std::to_string(cond.rows()) + " x " + std::to_string(cond.cols()) + ", " +
                                std::to_string(timesteps.size()) + " timesteps");
  }
  Prepare(ws);
  CachedSinusoidalEmbedding(timesteps, embed_dim_, &ws->temb_table, &ws->temb);
  const Matrix& time = Run(time_, ws->temb, ws);
  ws->c.resize(film_dim(), x.cols());
  ws->c.topRows(embed_dim_) = time;
  ws->c.bottomRows(cond_dim_) = cond;
  return ForwardTrunk(x, ws->c, ws);
}

template <class T>
void Denoiser<T>::Backward(const Matrix& dy, Workspace* ws, Matrix* dx, Matrix* dcond, Vector* grad) const {
  if (ws->nets.size() != modules_.size() || ws->c.cols() != dy.cols() || dy.rows() != sample_dim()) {
    throw std::logic_error("Denoiser::Backward: call Forward with this workspace (and batch size) first");
  }
  if (grad != nullptr && grad->size() != num_parameters()) {
    throw std::invalid_argument("Denoiser::Backward: grad has " + std::to_string(grad->size()) +
                                " entries, expected " + std::to_string(num_parameters()));
  }
  for (std::size_t i = 0; i < modules_.size(); ++i) ws->grads[i].setZero(modules_[i].net.num_parameters());
  BackwardTrunk(dy, ws, dx, &ws->dc);
  if (dcond != nullptr) *dcond = ws->dc.bottomRows(cond_dim_);
  if (grad == nullptr) return;
  ws->dtime = ws->dc.topRows(embed_dim_);
  Reverse(time_, ws->dtime, ws, nullptr);
  Index offset = 0;
  for (std::size_t i = 0; i < modules_.size(); ++i) {
    grad->segment(offset, ws->grads[i].size()) += ws->grads[i];
    offset += ws->grads[i].size();
  }
}

// ---------------------------------------------------------------------------------------------------
// MlpDenoiser

template <class T>
MlpDenoiser<T>::MlpDenoiser(const DenoiserConfig& config, int horizon, int action_dim, int cond_dim, Rng* rng)
    : Denoiser<T>(config, horizon, action_dim, cond_dim, rng) {
  const nn::Activation act = config.mlp.activation;
  int in = this->sample_dim();
  for (std::size_t i = 0; i < config.mlp.hidden_dims.size(); ++i) {
    const int w = config.mlp.hidden_dims[i];
    const std::string name = "layers." + std::to_string(i);
    Layer l;
    l.width = w;
    nn::Sequential<T> linear;
    linear.Add(std::make_unique<nn::Linear<T>>(
                   in, w, nn::InitSpec{nn::InitScheme::kKaimingUniform, nn::InitGain(act)}),
               rng);
    l.linear = this->AddModule(name + ".linear", std::move(linear));
    l.film = this->AddModule(name + ".film", FilmGenerator<T>(this->film_dim(), w, rng));
    nn::Sequential<T> activation;
    activation.Add(std::make_unique<nn::ActivationLayer<T>>(act, w));
    l.act = this->AddModule(name + ".act", std::move(activation));
    l.v = this->AddActivations(1);
    layers_.push_back(l);
    in = w;
  }
  nn::Sequential<T> out;
  out.Add(std::make_unique<nn::Linear<T>>(in, this->sample_dim(),
                                          nn::InitSpec{nn::InitScheme::kKaimingUniform, 1.0}),
          rng);
  out_ = this->AddModule("out", std::move(out));
  // Backward scratch: dh, dv, du, dsb, dc_i.
  this->AddActivations(5);
}

template <class T>
const typename MlpDenoiser<T>::Matrix& MlpDenoiser<T>::ForwardTrunk(const Matrix& x, const Matrix& c,
                                                                    Workspace* ws) const {
  const Matrix* h = &x;
  for (const Layer& l : layers_) {
    const Matrix& u = this->Run(l.linear, *h, ws);
    const Matrix& sb = this->Run(l.film, c, ws);
    FilmForward(u, sb, l.width, &ws->act[l.v]);
    h = &this->Run(l.act, ws->act[l.v], ws);
  }
  return this->Run(out_, *h, ws);
}

template <class T>
void MlpDenoiser<T>::BackwardTrunk(const Matrix& dy, Workspace* ws, Matrix* dx, Matrix* dc) const {
  const int s = layers_.back().v + 1;  // the scratch block
  Matrix &dh = ws->dact[s], &dv = ws->dact[s + 1], &du = ws->dact[s + 2], &dsb = ws->dact[s + 3],
         &dci = ws->dact[s + 4];
  dc->setZero(this->film_dim(), dy.cols());
  this->Reverse(out_, dy, ws, &dh);
  for (std::size_t i = layers_.size(); i-- > 0;) {
    const Layer& l = layers_[i];
    this->Reverse(l.act, dh, ws, &dv);
    const Matrix& u = ws->nets[l.linear].output(0);
    const Matrix& sb = ws->nets[l.film].output(1);
    FilmBackward(u, sb, dv, l.width, &du, &dsb);
    this->Reverse(l.film, dsb, ws, &dci);
    *dc += dci;
    this->Reverse(l.linear, du, ws, i == 0 ? dx : &dh);
  }
}

// ---------------------------------------------------------------------------------------------------
// UnetDenoiser

template <class T>
UnetDenoiser<T>::UnetDenoiser(const DenoiserConfig& config, int horizon, int action_dim, int cond_dim,
                              Rng* rng)
    : Denoiser<T>(config, horizon, action_dim, cond_dim, rng) {
  const UnetDenoiserConfig& u = config.unet;
  const int levels = static_cast<int>(u.down_dims.size());
  if (levels < 1) throw std::invalid_argument("UnetDenoiser: down_dims needs at least one level");
  if (horizon % (1 << (levels - 1)) != 0) {
    const SourceLocation where = u.where.file.empty() ? SourceLocation{"denoiser.unet", 0, 0} : u.where;
    throw ConfigError(where, "the unet's " + std::to_string(levels) + " levels halve the horizon " +
                                 std::to_string(levels - 1) + " times, so it must be divisible by " +
                                 std::to_string(1 << (levels - 1)) + " (horizon = " +
                                 std::to_string(horizon) + "); use fewer down_dims or another horizon");
  }
  for (int d : u.down_dims) {
    if (d % u.n_groups != 0)
      throw std::invalid_argument("UnetDenoiser: n_groups must divide every down_dims entry");
  }
  const auto name = [](const std::string& a, int i) { return a + "." + std::to_string(i); };
  std::vector<int> lengths(levels);
  lengths[0] = horizon;
  for (int i = 1; i < levels; ++i) lengths[i] = lengths[i - 1] / 2;
  kernel_ = u.kernel_size;
  groups_ = u.n_groups;
  int channels = action_dim;
  for (int i = 0; i < levels; ++i) {
    Level level;
    const int d = u.down_dims[i];
    level.r0 = MakeResBlock(name("down", i) + ".0", channels, d, lengths[i], rng);
    level.r1 = MakeResBlock(name("down", i) + ".1", d, d, lengths[i], rng);
    if (i + 1 < levels) {
      nn::Sequential<T> down;
      down.Add(std::make_unique<nn::Conv1d<T>>(nn::Conv1dShape{d, d, lengths[i], 3, 2, 1},
                                               nn::InitSpec{nn::InitScheme::kKaimingUniform, 1.0}),
               rng);
      level.resample = this->AddModule(name("down", i) + ".downsample", std::move(down));
    }
    down_.push_back(level);
    channels = d;
  }
  for (int r = 0; r < 2; ++r)
    mid_.push_back(MakeResBlock(name("mid", r), channels, channels, lengths.back(), rng));
  for (int j = 0; j + 1 < levels; ++j) {
    const int i = levels - 1 - j;
    Level level;
    const int d_in = u.down_dims[i], d_out = u.down_dims[i - 1];
    level.concat = this->AddActivations(1);
    level.r0 = MakeResBlock(name("up", j) + ".0", 2 * d_in, d_out, lengths[i], rng);
    level.r1 = MakeResBlock(name("up", j) + ".1", d_out, d_out, lengths[i], rng);
    nn::Sequential<T> upsample;
    upsample.Add(std::make_unique<nn::ConvTranspose1d<T>>(nn::Conv1dShape{d_out, d_out, lengths[i], 4, 2, 1},
                                                          nn::InitSpec{nn::InitScheme::kKaimingUniform, 1.0}),
                 rng);
    level.resample = this->AddModule(name("up", j) + ".upsample", std::move(upsample));
    up_.push_back(level);
  }
  nn::Sequential<T> final;
  const int d0 = u.down_dims[0];
  AddConvBlock<T>(&final, d0, d0, horizon, u.kernel_size, u.n_groups, rng);
  final.Add(std::make_unique<nn::Conv1d<T>>(nn::Conv1dShape{d0, action_dim, horizon, 1, 1, 0},
                                            nn::InitSpec{nn::InitScheme::kKaimingUniform, 1.0}),
            rng);
  final_ = this->AddModule("final", std::move(final));
  g0_ = this->AddActivations(8);
  g1_ = g0_ + 1;
  g2_ = g0_ + 2;
  df_ = g0_ + 3;
  da_ = g0_ + 4;
  dsb_ = g0_ + 5;
  dres_ = g0_ + 6;
  dci_ = g0_ + 7;
  for (int i = 0; i < levels; ++i) dskip_.push_back(this->AddActivations(1));
}

template <class T>
typename UnetDenoiser<T>::ResBlock UnetDenoiser<T>::MakeResBlock(const std::string& name, int in_channels,
                                                                 int out_channels, int length, Rng* rng) {
  ResBlock r;
  r.channels = out_channels;
  r.length = length;
  nn::Sequential<T> conv0, conv1;
  AddConvBlock<T>(&conv0, in_channels, out_channels, length, kernel_, groups_, rng);
  r.conv0 = this->AddModule(name + ".conv0", std::move(conv0));
  r.film = this->AddModule(name + ".film", FilmGenerator<T>(this->film_dim(), out_channels, rng));
  AddConvBlock<T>(&conv1, out_channels, out_channels, length, kernel_, groups_, rng);
  r.conv1 = this->AddModule(name + ".conv1", std::move(conv1));
  r.res = -1;
  if (in_channels != out_channels) {
    nn::Sequential<T> res;
    res.Add(std::make_unique<nn::Conv1d<T>>(nn::Conv1dShape{in_channels, out_channels, length, 1, 1, 0},
                                            nn::InitSpec{nn::InitScheme::kKaimingUniform, 1.0}),
            rng);
    r.res = this->AddModule(name + ".res", std::move(res));
  }
  r.f = this->AddActivations(2);
  r.out = r.f + 1;
  return r;
}

template <class T>
const typename UnetDenoiser<T>::Matrix& UnetDenoiser<T>::RunBlock(const ResBlock& r, const Matrix& x,
                                                                  const Matrix& c, Workspace* ws) const {
  const Matrix& a = this->Run(r.conv0, x, ws);
  const Matrix& sb = this->Run(r.film, c, ws);
  FilmForward(a, sb, r.channels, &ws->act[r.f]);
  const Matrix& b = this->Run(r.conv1, ws->act[r.f], ws);
  Matrix& out = ws->act[r.out];
  if (r.res >= 0) {
    out = this->Run(r.res, x, ws);
    out += b;
  } else {
    out = b + x;
  }
  return out;
}

template <class T>
void UnetDenoiser<T>::ReverseBlock(const ResBlock& r, const Matrix& dout, Workspace* ws, Matrix* dx,
                                   Matrix* dc) const {
  Matrix &df = ws->dact[df_], &da = ws->dact[da_], &dsb = ws->dact[dsb_], &dci = ws->dact[dci_];
  this->Reverse(r.conv1, dout, ws, &df);
  const Matrix& a = ws->nets[r.conv0].output(2);
  const Matrix& sb = ws->nets[r.film].output(1);
  FilmBackward(a, sb, df, r.channels, &da, &dsb);
  this->Reverse(r.film, dsb, ws, &dci);
  *dc += dci;
  this->Reverse(r.conv0, da, ws, dx);
  if (r.res >= 0) {
    this->Reverse(r.res, dout, ws, &ws->dact[dres_]);
    *dx += ws->dact[dres_];
  } else {
    *dx += dout;
  }
}

template <class T>
const typename UnetDenoiser<T>::Matrix& UnetDenoiser<T>::ForwardTrunk(const Matrix& x, const Matrix& c,
                                                                      Workspace* ws) const {
  const Matrix* cur = &x;
  for (const Level& level : down_) {
    cur = &RunBlock(level.r0, *cur, c, ws);
    cur = &RunBlock(level.r1, *cur, c, ws);
    if (level.resample >= 0) cur = &this->Run(level.resample, *cur, ws);
  }
  for (const ResBlock& r : mid_) cur = &RunBlock(r, *cur, c, ws);
  const int levels = static_cast<int>(down_.size());
  int channels = mid_.back().channels;
  for (int j = 0; j + 1 < levels; ++j) {
    const Level& level = up_[j];
    const ResBlock& skip = down_[levels - 1 - j].r1;
    ConcatChannels(*cur, channels, ws->act[skip.out], skip.channels, skip.length, &ws->act[level.concat]);
    cur = &RunBlock(level.r0, ws->act[level.concat], c, ws);
    cur = &RunBlock(level.r1, *cur, c, ws);
    cur = &this->Run(level.resample, *cur, ws);
    channels = level.r1.channels;
  }
  return this->Run(final_, *cur, ws);
}

template <class T>
void UnetDenoiser<T>::BackwardTrunk(const Matrix& dy, Workspace* ws, Matrix* dx, Matrix* dc) const {
  dc->setZero(this->film_dim(), dy.cols());
  // g: the adjoint of the current activation; ping-pongs between g0 and g1 (g2 holds a block's input).
  Matrix* g = &ws->dact[g0_];
  Matrix* other = &ws->dact[g1_];
  Matrix& gin = ws->dact[g2_];
  this->Reverse(final_, dy, ws, g);
  const int levels = static_cast<int>(down_.size());
  for (int j = levels - 2; j >= 0; --j) {
    const Level& level = up_[j];
    const ResBlock& skip = down_[levels - 1 - j].r1;
    this->Reverse(level.resample, *g, ws, other);
    ReverseBlock(level.r1, *other, ws, g, dc);
    ReverseBlock(level.r0, *g, ws, &gin, dc);
    const int channels = j == 0 ? mid_.back().channels : up_[j - 1].r1.channels;
    SplitChannels(gin, channels, skip.channels, skip.length, g, &ws->dact[dskip_[levels - 1 - j]]);
  }
  for (std::size_t r = mid_.size(); r-- > 0;) {
    ReverseBlock(mid_[r], *g, ws, other, dc);
    std::swap(g, other);
  }
  for (int i = levels - 1; i >= 0; --i) {
    const Level& level = down_[i];
    if (level.resample >= 0) {
      this->Reverse(level.resample, *g, ws, other);
      std::swap(g, other);
    }
    if (i >= 1) *g += ws->dact[dskip_[i]];  // skip_i also fed up level levels - 1 - i
    ReverseBlock(level.r1, *g, ws, other, dc);
    if (i == 0) {
      if (dx != nullptr) {
        ReverseBlock(level.r0, *other, ws, dx, dc);
      } else {
        ReverseBlock(level.r0, *other, ws, g, dc);
      }
    } else {
      ReverseBlock(level.r0, *other, ws, g, dc);
    }
  }
}

template <class T>
std::unique_ptr<Denoiser<T>> MakeDenoiser(const DenoiserConfig& config, int horizon, int action_dim,
                                          int cond_dim, Rng* rng) {
  CheckValid(config, "MakeDenoiser");
  switch (config.kind) {
    case DenoiserKind::kMlp:
      return std::make_unique<MlpDenoiser<T>>(config, horizon, action_dim, cond_dim, rng);
    case DenoiserKind::kUnet:
      return std::make_unique<UnetDenoiser<T>>(config, horizon, action_dim, cond_dim, rng);
  }
  throw std::invalid_argument("MakeDenoiser: unknown kind");
}

template void SinusoidalEmbedding<float>(const std::vector<int>&, int, nn::Matrix<float>*);
template void SinusoidalEmbedding<double>(const std::vector<int>&, int, nn::Matrix<double>*);
template void CachedSinusoidalEmbedding<float>(const std::vector<int>&, int, nn::Matrix<float>*,
                                               nn::Matrix<float>*);
template void CachedSinusoidalEmbedding<double>(const std::vector<int>&, int, nn::Matrix<double>*,
                                                nn::Matrix<double>*);
template void FilmForward<float>(const nn::Matrix<float>&, const nn::Matrix<float>&, Index,
                                 nn::Matrix<float>*);
template void FilmForward<double>(const nn::Matrix<double>&, const nn::Matrix<double>&, Index,
                                  nn::Matrix<double>*);
template void FilmBackward<float>(const nn::Matrix<float>&, const nn::Matrix<float>&,
                                  const nn::Matrix<float>&, Index, nn::Matrix<float>*, nn::Matrix<float>*);
template void FilmBackward<double>(const nn::Matrix<double>&, const nn::Matrix<double>&,
                                   const nn::Matrix<double>&, Index, nn::Matrix<double>*,
                                   nn::Matrix<double>*);
template std::unique_ptr<Denoiser<float>> MakeDenoiser<float>(const DenoiserConfig&, int, int, int, Rng*);
template std::unique_ptr<Denoiser<double>> MakeDenoiser<double>(const DenoiserConfig&, int, int, int, Rng*);
template class Denoiser<float>;
template class Denoiser<double>;
template class MlpDenoiser<float>;
template class MlpDenoiser<double>;
template class UnetDenoiser<float>;
template class UnetDenoiser<double>;

}  // namespace difftop
