#include "core/dataset.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "core/demo_file.h"
#include "core/errors.h"
#include "core/rng.h"

namespace difftop {
namespace {

std::string Join(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : ", ") + x;
  return s.empty() ? "none" : s;
}

bool Has(const std::vector<std::string>& v, const std::string& x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}

std::string RecordHint(const std::string& task, const std::string& mode, const std::string& path) {
  return "record them with `difftop demos --task " + (task.empty() ? std::string("<task>") : task) +
         " --obs " + mode + " --out " + path + "`";
}

// Actions are normalized to [-1, 1] (the file comment); anything past this is damage, not data.
constexpr double kMaxAbsAction = 1e6;

std::string Number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%g", x);
  return buf;
}

// DataError at the first value of `values` (rows of `row_size`, one per step) that is NaN or infinite, or
// larger in magnitude than `max_abs`: "<file>: /data/demo_3/actions: step 17, value 2 is nan (...)".
void CheckValues(const std::string& path, const std::string& object, const std::vector<float>& values,
                 int64_t row_size, double max_abs, uint64_t seed) {
  for (std::size_t i = 0; i < values.size(); ++i) {
    const float v = values[i];
    if (std::isfinite(v) && std::abs(v) <= max_abs) continue;
    const int64_t row = row_size > 0 ? static_cast<int64_t>(i) / row_size : 0;
    const int64_t col = row_size > 0 ? static_cast<int64_t>(i) % row_size : 0;
    const std::string beyond = std::isfinite(v) ? ", beyond the limit " + Number(max_abs) : "";
    throw DataError({path, 0, 0}, object + ": step " + std::to_string(row) + " (row " + std::to_string(row) +
                                      "), value " + std::to_string(col) + " is " + Number(v) + beyond +
                                      " (the demonstration of seed " + std::to_string(seed) +
                                      "): the file is damaged; record it again with `difftop demos`");
  }
}

}  // namespace

const std::vector<std::string>& ObservationModes() {
  static const std::vector<std::string> modes = {"state", "rgb", "pointcloud"};
  return modes;
}

DemoDataset::DemoDataset(const std::string& path, const DemoDatasetOptions& options)
    : path_(path), options_(options) {
  const std::string& mode = options.obs_mode;
  if (!Has(ObservationModes(), mode)) {
    throw std::invalid_argument("DemoDataset: unknown observation mode '" + mode +
                                "' (valid: " + Join(ObservationModes()) + ")");
  }
  if (options.n_obs < 1 || options.horizon < 1) {
    throw std::invalid_argument("DemoDataset: need n_obs >= 1 and horizon >= 1");
  }
  if (!(options.val_fraction >= 0.0 && options.val_fraction < 1.0)) {
    throw std::invalid_argument("DemoDataset: val_fraction must be in [0, 1)");
  }
  const h5::File file = h5::File::Open(path);  // once: Open checks the whole-file digest
  const DemoFileInfo info = ReadDemoFileInfo(file, path);
  task_ = info.task;
  env_meta_ = info.env_meta;
  if (info.num_demos == 0) {
    throw DataError({path, 0, 0}, "/data: the file holds no demonstrations (attempted " +
                                      std::to_string(info.attempted) + ", dropped " +
                                      std::to_string(info.dropped) + "); " + RecordHint(task_, mode, path));
  }
  // The keys the mode needs.
  std::vector<std::string> cameras = options.cameras;
  if (mode == "rgb" && cameras.empty()) {
    for (const std::string& k : info.obs_keys) {
      if (k.rfind("rgb_", 0) == 0) cameras.push_back(k.substr(4));
    }
    std::sort(cameras.begin(), cameras.end());
    if (cameras.empty()) {
      throw DataError({path, 0, 0},
                      "/data/demo_0/obs: observation mode 'rgb' needs an rgb_<camera> key, but the file "
                      "has obs keys: " +
                          Join(info.obs_keys) + "; " + RecordHint(task_, "rgb", path));
    }
  }
  std::vector<std::string> keys = {"agent_pos"};
  if (mode == "state") keys.push_back("object");
  if (mode == "rgb") {
    for (const std::string& c : cameras) keys.push_back("rgb_" + c);
  }
  if (mode == "pointcloud") keys.push_back("points");
  for (const std::string& k : keys) {
    if (!Has(info.obs_keys, k)) {
      throw DataError({path, 0, 0}, "/data/demo_0/obs/" + k + ": missing: observation mode '" + mode +
                                        "' needs key '" + k + "', but the file has obs keys: " +
                                        Join(info.obs_keys) + "; " + RecordHint(task_, mode, path));
    }
  }
  // Shapes from demo_0.
  auto shape_of = [&](const std::string& k) { return info.datasets.at("obs/" + k).shape; };
  auto bad_shape = [&](const std::string& k, const std::string& expected) {
    return DataError({path, 0, 0}, "/data/demo_0/obs/" + k + ": shape " + h5::ShapeToString(shape_of(k)) +
                                       ", expected " + expected +
                                       "; the file was not written by `difftop demos`?");
  };
  const h5::Shape ap = shape_of("agent_pos");
  if (ap.size() != 2) throw bad_shape("agent_pos", "(T, P)");
  dims_.proprio_dim = static_cast<int>(ap[1]);
  if (mode == "state") {
    const h5::Shape s = shape_of("object");
    if (s.size() != 2) throw bad_shape("object", "(T, S)");
    dims_.state_dim = static_cast<int>(s[1]);
  }
  for (const std::string& c : mode == "rgb" ? cameras : std::vector<std::string>{}) {
    const h5::Shape s = shape_of("rgb_" + c);
    if (s.size() != 4 || s[3] != 3 || info.datasets.at("obs/rgb_" + c).dtype != h5::DType::kUint8) {
      throw bad_shape("rgb_" + c, "uint8 (T, H, W, 3)");
    }
    dims_.cameras.push_back({c, static_cast<int>(s[1]), static_cast<int>(s[2])});
  }
  if (mode == "pointcloud") {
    const h5::Shape s = shape_of("points");
    if (s.size() != 3 || (s[2] != 3 && s[2] != 6)) throw bad_shape("points", "(T, N, 3 or 6)");
    dims_.num_points = static_cast<int>(s[1]);
    dims_.point_rows = static_cast<int>(s[2]);
  }
  // Episodes.
  const int num = options.max_episodes > 0 ? std::min(options.max_episodes, info.num_demos) : info.num_demos;
  episodes_.resize(num);
  for (int e = 0; e < num; ++e) {
    DemoEpisode d = ReadDemoEpisode(file, path, e, keys);
    const std::string where = "/data/demo_" + std::to_string(e);
    if (e == 0) action_dim_ = d.action_dim;
    if (d.action_dim != action_dim_) {
      throw DataError({path, 0, 0}, where + "/actions: " + std::to_string(d.action_dim) +
                                        " columns, demo_0 has " + std::to_string(action_dim_));
    }
    CheckValues(path, where + "/actions", d.actions, action_dim_, kMaxAbsAction, d.seed);
    for (const auto& [key, a] : d.obs) {
      if (!a.is_uint8) CheckValues(path, where + "/obs/" + key, a.f32, a.step_size(), HUGE_VAL, d.seed);
    }
    Episode& ep = episodes_[e];
    ep.seed = d.seed;
    ep.length = static_cast<int>(d.num_samples());
    ep.actions = std::move(d.actions);
    auto take = [&](const std::string& k, int64_t step_size) -> ObsArray& {
      ObsArray& a = d.obs.at(k);
      if (a.step_size() != step_size || a.steps() != ep.length) {
        throw DataError({path, 0, 0}, where + "/obs/" + k + ": " + std::to_string(a.steps()) + " steps of " +
                                          std::to_string(a.step_size()) + " values, expected " +
                                          std::to_string(ep.length) + " of " + std::to_string(step_size) +
                                          " (as in demo_0)");
      }
      return a;
    };
    ep.proprio = std::move(take("agent_pos", dims_.proprio_dim).f32);
    if (dims_.state_dim > 0) ep.state = std::move(take("object", dims_.state_dim).f32);
    for (const CameraDims& c : dims_.cameras) {
      ObsArray& a = take("rgb_" + c.name, static_cast<int64_t>(c.height) * c.width * 3);
      if (!a.is_uint8)
        throw DataError({path, 0, 0}, where + "/obs/rgb_" + c.name + ": expected uint8 images");
      ep.rgb.push_back(std::move(a.u8));
    }
    if (dims_.point_rows > 0) {
      ep.points = std::move(take("points", static_cast<int64_t>(dims_.num_points) * dims_.point_rows).f32);
    }
  }
  // Split by episode.
  std::vector<int> order(num);
  for (int e = 0; e < num; ++e) order[e] = e;
  Rng rng(options.split_seed);
  for (int i = num - 1; i > 0; --i) std::swap(order[i], order[rng.UniformInt(static_cast<uint64_t>(i) + 1)]);
  int n_val = static_cast<int>(std::lround(options.val_fraction * num));
  if (options.val_fraction > 0.0 && num >= 2) n_val = std::max(n_val, 1);
  n_val = std::min(n_val, num - 1);
  val_episodes_.assign(order.begin(), order.begin() + n_val);
  train_episodes_.assign(order.begin() + n_val, order.end());
  std::sort(val_episodes_.begin(), val_episodes_.end());
  std::sort(train_episodes_.begin(), train_episodes_.end());
  for (int e : train_episodes_) {
    for (int t = 0; t < episodes_[e].length; ++t) train_samples_.push_back({e, t});
  }
  for (int e : val_episodes_) {
    for (int t = 0; t < episodes_[e].length; ++t) val_samples_.push_back({e, t});
  }
}

Eigen::Map<const Eigen::VectorXf> DemoDataset::action(int e, int t) const {
  const Episode& ep = episodes_.at(e);
  if (t < 0 || t >= ep.length) throw std::out_of_range("DemoDataset::action: t out of range");
  return Eigen::Map<const Eigen::VectorXf>(ep.actions.data() + static_cast<std::size_t>(t) * action_dim_,
                                           action_dim_);
}

ObsNormalizers DemoDataset::FitObsNormalizers(nn::Normalizer::Kind kind) const {
  std::vector<int> eps = train_episodes_;
  if (eps.empty()) {
    for (int e = 0; e < num_episodes(); ++e) eps.push_back(e);
  }
  auto fit = [&](int dim, const std::vector<float> Episode::*field) {
    if (dim == 0) return nn::Normalizer();
    if (kind == nn::Normalizer::Kind::kIdentity) return nn::Normalizer::Identity(dim);
    int64_t steps = 0;
    for (int e : eps) steps += episodes_[e].length;
    Eigen::MatrixXd data(dim, steps);
    int64_t col = 0;
    for (int e : eps) {
      const Episode& ep = episodes_[e];
      data.middleCols(col, ep.length) =
          Eigen::Map<const Eigen::MatrixXf>((ep.*field).data(), dim, ep.length).cast<double>();
      col += ep.length;
    }
    return kind == nn::Normalizer::Kind::kMinMax ? nn::Normalizer::FitMinMax(data)
                                                 : nn::Normalizer::FitMeanStd(data);
  };
  ObsNormalizers n;
  n.proprio = fit(dims_.proprio_dim, &Episode::proprio);
  n.state = fit(dims_.state_dim, &Episode::state);
  return n;
}

void DemoDataset::CopyFrame(const Episode& ep, int t, int sample, int frame, ObsBatch* out) const {
  const int P = dims_.proprio_dim, S = dims_.state_dim;
  out->proprio.block(frame * P, sample, P, 1) =
      Eigen::Map<const Eigen::VectorXf>(ep.proprio.data() + static_cast<std::size_t>(t) * P, P);
  if (S > 0) {
    out->state.block(frame * S, sample, S, 1) =
        Eigen::Map<const Eigen::VectorXf>(ep.state.data() + static_cast<std::size_t>(t) * S, S);
  }
  const std::size_t index = static_cast<std::size_t>(sample) * out->n_obs + frame;
  for (std::size_t c = 0; c < dims_.cameras.size(); ++c) {
    const std::size_t bytes = static_cast<std::size_t>(dims_.cameras[c].height) * dims_.cameras[c].width * 3;
    std::memcpy(out->rgb[c].data() + index * bytes, ep.rgb[c].data() + static_cast<std::size_t>(t) * bytes,
                bytes);
  }
  if (dims_.point_rows > 0) {
    const std::size_t n = static_cast<std::size_t>(dims_.point_rows) * dims_.num_points;
    std::memcpy(out->points.data() + index * n, ep.points.data() + static_cast<std::size_t>(t) * n,
                n * sizeof(float));
  }
}

void DemoDataset::CopyWindow(const Episode& ep, int t, int sample, ObsBatch* out) const {
  const int n = out->n_obs;
  for (int f = 0; f < n; ++f) CopyFrame(ep, std::max(0, t - (n - 1) + f), sample, f, out);
}

void DemoDataset::FillBatch(std::span<const SampleIndex> samples, DemoBatch* batch,
                            bool with_next_obs) const {
  const int B = static_cast<int>(samples.size()), H = options_.horizon, na = action_dim_;
  for (const SampleIndex& s : samples) {
    if (s.episode < 0 || s.episode >= num_episodes() || s.t < 0 || s.t >= episodes_[s.episode].length) {
      throw std::out_of_range("DemoDataset::FillBatch: sample (episode " + std::to_string(s.episode) +
                              ", t " + std::to_string(s.t) + ") is outside the data");
    }
  }
  batch->obs.Resize(dims_, B, options_.n_obs);
  batch->actions.resize(static_cast<Eigen::Index>(H) * na, B);
  batch->num_valid_actions.resize(B);
  batch->num_valid_next_obs.resize(B);
  batch->samples.assign(samples.begin(), samples.end());
  if (with_next_obs) {
    batch->next_obs.Resize(dims_, B * H, options_.n_obs);
  } else if (batch->next_obs.batch_size != 0) {
    batch->next_obs = ObsBatch();
  }
  for (int b = 0; b < B; ++b) {
    const Episode& ep = episodes_[samples[b].episode];
    const int t = samples[b].t, T = ep.length;
    CopyWindow(ep, t, b, &batch->obs);
    for (int k = 0; k < H; ++k) {
      const int tk = std::min(t + k, T - 1);
      std::memcpy(batch->actions.col(b).data() + static_cast<std::size_t>(k) * na,
                  ep.actions.data() + static_cast<std::size_t>(tk) * na, sizeof(float) * na);
    }
    batch->num_valid_actions[b] = std::min(H, T - t);
    batch->num_valid_next_obs[b] = std::min(H, T - 1 - t);
    if (with_next_obs) {
      for (int k = 1; k <= H; ++k) CopyWindow(ep, std::min(t + k, T - 1), b * H + k - 1, &batch->next_obs);
    }
  }
}

}  // namespace difftop
