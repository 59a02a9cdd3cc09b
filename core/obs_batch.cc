#include "core/obs_batch.h"

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace difftop {
namespace {

std::string Size(Eigen::Index rows, Eigen::Index cols) {
  return std::to_string(rows) + " x " + std::to_string(cols);
}

// Applies y = x * scale + offset to every P-row block of `m` (P = normalizer.dim()).
template <class T>
void NormalizeBlocks(const nn::Normalizer& n, const char* what,
                     Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>* m) {
  if (m->size() == 0) return;
  const Eigen::Index p = n.dim();
  if (p == 0 || m->rows() % p != 0) {
    throw std::invalid_argument(std::string("ObsNormalizers::Apply: ") + what + " has " +
                                std::to_string(m->rows()) + " rows, not a multiple of the normalizer's " +
                                std::to_string(p));
  }
  Eigen::Map<Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>> frames(m->data(), p, m->size() / p);
  const Eigen::Array<T, Eigen::Dynamic, 1> s = n.scale().cast<T>().array(), o = n.offset().cast<T>().array();
  frames.array().colwise() *= s;
  frames.array().colwise() += o;
  if (n.kind() != nn::Normalizer::Kind::kIdentity) {
    const T clip = static_cast<T>(ObsNormalizers::kClip);
    frames = frames.cwiseMax(-clip).cwiseMin(clip);
  }
}

}  // namespace

bool ObsDims::operator==(const ObsDims& o) const {
  if (proprio_dim != o.proprio_dim || state_dim != o.state_dim || point_rows != o.point_rows ||
      num_points != o.num_points || cameras.size() != o.cameras.size()) {
    return false;
  }
  for (std::size_t i = 0; i < cameras.size(); ++i) {
    if (cameras[i].name != o.cameras[i].name || cameras[i].height != o.cameras[i].height ||
        cameras[i].width != o.cameras[i].width) {
      return false;
    }
  }
  return true;
}

template <class T>
void ObsBatchT<T>::Resize(const ObsDims& dims, int b, int n) {
  if (b < 0 || n < 1) throw std::invalid_argument("ObsBatch::Resize: need batch_size >= 0 and n_obs >= 1");
  batch_size = b;
  n_obs = n;
  const int frames = b * n;
  proprio.resize(n * dims.proprio_dim, b);
  if (dims.state_dim > 0) {
    state.resize(n * dims.state_dim, b);
  } else {
    state.resize(0, 0);
  }
  rgb.resize(dims.cameras.size());
  for (std::size_t c = 0; c < dims.cameras.size(); ++c) {
    rgb[c].resize(static_cast<std::size_t>(frames) * dims.cameras[c].height * dims.cameras[c].width * 3);
  }
  if (dims.point_rows > 0) {
    points.resize(dims.point_rows, static_cast<Eigen::Index>(frames) * dims.num_points);
  } else {
    points.resize(0, 0);
  }
}

template <class T>
void SetObsFrame(const Observation& obs, const ObsDims& dims, int sample, int frame, ObsBatchT<T>* batch) {
  if (sample < 0 || sample >= batch->batch_size || frame < 0 || frame >= batch->n_obs) {
    throw std::invalid_argument("SetObsFrame: sample " + std::to_string(sample) + ", frame " +
                                std::to_string(frame) + " is outside the batch (" +
                                std::to_string(batch->batch_size) + " samples of " +
                                std::to_string(batch->n_obs) + " frames)");
  }
  const int P = dims.proprio_dim, S = dims.state_dim;
  if (obs.proprio.size() != P) {
    throw std::invalid_argument("SetObsFrame: proprio has " + std::to_string(obs.proprio.size()) +
                                " values, the policy expects " + std::to_string(P));
  }
  batch->proprio.block(frame * P, sample, P, 1) = obs.proprio.cast<T>();
  if (S > 0) {
    if (obs.state.size() != S) {
      throw std::invalid_argument("SetObsFrame: state has " + std::to_string(obs.state.size()) +
                                  " values, the policy expects " + std::to_string(S));
    }
    batch->state.block(frame * S, sample, S, 1) = obs.state.cast<T>();
  }
  const int64_t index = static_cast<int64_t>(sample) * batch->n_obs + frame;
  for (std::size_t c = 0; c < dims.cameras.size(); ++c) {
    const CameraDims& cam = dims.cameras[c];
    auto it = std::find_if(obs.images.begin(), obs.images.end(),
                           [&](const CameraImage& v) { return v.name == cam.name; });
    if (it == obs.images.end()) {
      std::string have;
      for (const CameraImage& v : obs.images) have += (have.empty() ? "" : ", ") + v.name;
      throw std::invalid_argument("SetObsFrame: the observation has no image of camera '" + cam.name +
                                  "' (it has: " + (have.empty() ? "none" : have) + ")");
    }
    const std::size_t bytes = static_cast<std::size_t>(cam.height) * cam.width * 3;
    if (it->intrinsics.height != cam.height || it->intrinsics.width != cam.width || it->rgb.size() != bytes) {
      throw std::invalid_argument("SetObsFrame: camera '" + cam.name + "' gives " +
                                  Size(it->intrinsics.height, it->intrinsics.width) + " images (" +
                                  std::to_string(it->rgb.size()) + " bytes), the policy expects " +
                                  Size(cam.height, cam.width));
    }
    std::memcpy(batch->rgb[c].data() + index * bytes, it->rgb.data(), bytes);
  }
  if (dims.point_rows > 0) {
    if (obs.points.rows() != dims.point_rows || obs.points.cols() != dims.num_points) {
      throw std::invalid_argument("SetObsFrame: points are " + Size(obs.points.rows(), obs.points.cols()) +
                                  ", the policy expects " + Size(dims.point_rows, dims.num_points));
    }
    batch->points.middleCols(index * dims.num_points, dims.num_points) = obs.points.cast<T>();
  }
}

template <class T>
void ObsNormalizers::Apply(ObsBatchT<T>* batch) const {
  NormalizeBlocks(proprio, "proprio", &batch->proprio);
  NormalizeBlocks(state, "state", &batch->state);
}

template struct ObsBatchT<float>;
template struct ObsBatchT<double>;
Observation GetObsFrame(const ObsBatch& batch, const ObsDims& dims, int sample, int frame) {
  if (sample < 0 || sample >= batch.batch_size || frame < 0 || frame >= batch.n_obs) {
    throw std::invalid_argument("GetObsFrame: sample " + std::to_string(sample) + ", frame " + std::to_string(frame) +
                                " is outside the batch");
  }
  Observation obs;
  const int P = dims.proprio_dim, S = dims.state_dim;
  obs.proprio = batch.proprio.block(frame * P, sample, P, 1);
  if (S > 0) obs.state = batch.state.block(frame * S, sample, S, 1);
  const int64_t index = static_cast<int64_t>(sample) * batch.n_obs + frame;
  for (std::size_t c = 0; c < dims.cameras.size(); ++c) {
    const CameraDims& cam = dims.cameras[c];
    const std::size_t bytes = static_cast<std::size_t>(cam.height) * cam.width * 3;
    CameraImage img;
    img.name = cam.name;
    img.intrinsics.height = cam.height;
    img.intrinsics.width = cam.width;
    img.rgb.assign(batch.rgb[c].begin() + index * bytes, batch.rgb[c].begin() + (index + 1) * bytes);
    obs.images.push_back(std::move(img));
  }
  if (dims.point_rows > 0) obs.points = batch.points.middleCols(index * dims.num_points, dims.num_points);
  return obs;
}

void SelectWindows(const ObsBatch& in, const ObsDims& dims, const std::vector<int>& windows, ObsBatch* out) {
  const int B = static_cast<int>(windows.size()), F = in.n_obs;
  out->Resize(dims, B, F);
  for (int j = 0; j < B; ++j) {
    const int w = windows[j];
    if (w < 0 || w >= in.batch_size) throw std::invalid_argument("SelectWindows: window index out of range");
    out->proprio.col(j) = in.proprio.col(w);
    if (dims.state_dim > 0) out->state.col(j) = in.state.col(w);
    for (std::size_t c = 0; c < dims.cameras.size(); ++c) {
      const std::size_t bytes = static_cast<std::size_t>(dims.cameras[c].height) * dims.cameras[c].width * 3 * F;
      std::memcpy(out->rgb[c].data() + j * bytes, in.rgb[c].data() + w * bytes, bytes);
    }
    if (dims.point_rows > 0) {
      const int64_t n = static_cast<int64_t>(dims.num_points) * F;
      out->points.middleCols(j * n, n) = in.points.middleCols(w * n, n);
    }
  }
}

void ObsNormalizers::CheckFits(const ObsDims& dims, const std::string& who) const {
  if (proprio.dim() != dims.proprio_dim || state.dim() != dims.state_dim) {
    throw std::invalid_argument(who + ": normalizer dims " + std::to_string(proprio.dim()) + ", " +
                                std::to_string(state.dim()) + " do not fit proprio " +
                                std::to_string(dims.proprio_dim) + ", state " + std::to_string(dims.state_dim));
  }
}

ObsNormalizers ObsNormalizers::Identity(const ObsDims& dims) {
  ObsNormalizers n;
  n.proprio = nn::Normalizer::Identity(dims.proprio_dim);
  if (dims.state_dim > 0) n.state = nn::Normalizer::Identity(dims.state_dim);
  return n;
}

template void SetObsFrame<float>(const Observation&, const ObsDims&, int, int, ObsBatchT<float>*);
template void SetObsFrame<double>(const Observation&, const ObsDims&, int, int, ObsBatchT<double>*);
template void ObsNormalizers::Apply<float>(ObsBatchT<float>*) const;
template void ObsNormalizers::Apply<double>(ObsBatchT<double>*) const;

}  // namespace difftop
