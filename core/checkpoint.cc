#include "core/checkpoint.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <stdexcept>

#include "core/errors.h"

namespace difftop {
namespace {

constexpr const char* kFormat = "difftop-checkpoint";

[[noreturn]] void Fail(const std::string& file, const std::string& object, const std::string& message) {
  throw DataError({file, 0, 0}, object + ": " + message);
}

std::string Join(const std::vector<std::string>& names) {
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) out += (i ? ", " : "") + names[i];
  return out.empty() ? "none" : out;
}

// C-order (row-major) index i of `shape` -> its column-major (Fortran) index.
int64_t FortranIndex(int64_t i, const std::vector<int64_t>& shape) {
  int64_t f = 0, stride = 1;
  std::vector<int64_t> idx(shape.size());
  for (std::size_t d = shape.size(); d-- > 0;) {
    idx[d] = i % shape[d];
    i /= shape[d];
  }
  for (std::size_t d = 0; d < shape.size(); ++d) {
    f += idx[d] * stride;
    stride *= shape[d];
  }
  return f;
}

// The tensor `t` of the column-major flat storage `flat` as a row-major array of its shape.
template <class T>
std::vector<T> ToRowMajor(const T* flat, const nn::ParameterTensor& t) {
  std::vector<T> out(static_cast<std::size_t>(t.size()));
  const T* src = flat + t.offset;
  for (int64_t i = 0; i < static_cast<int64_t>(out.size()); ++i) out[i] = src[FortranIndex(i, t.shape)];
  return out;
}

template <class S, class T>
void FromRowMajor(const std::vector<S>& rows, const nn::ParameterTensor& t, T* flat) {
  T* dst = flat + t.offset;
  for (int64_t i = 0; i < static_cast<int64_t>(rows.size()); ++i)
    dst[FortranIndex(i, t.shape)] = static_cast<T>(rows[i]);
}

// DataError at the first stored value of tensor `object` that is NaN or infinite as a T (a double too large
// for a float network included): a network with such a weight computes nothing but NaN, so it is refused.
template <class T, class S>
void CheckFinite(const std::string& file, const std::string& object, const std::vector<S>& rows,
                 const nn::ParameterTensor& t) {
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const T v = static_cast<T>(rows[i]);
    if (std::isfinite(v)) continue;
    Fail(file, object,
         "value " + std::to_string(i) + " (row-major, of shape " + nn::ShapeString(t.shape) + ") is " +
             (std::isnan(v) ? std::string("nan") : v > 0 ? std::string("inf") : std::string("-inf")) +
             ": a non-finite weight; the checkpoint is damaged or was saved from a diverged run (retrain it, "
             "e.g. with a lower optimizer.lr)");
  }
}

void CheckTensorsFit(const std::vector<nn::ParameterTensor>& tensors, nn::Index size,
                     const std::string& what) {
  for (const nn::ParameterTensor& t : tensors) {
    if (t.offset < 0 || t.offset + t.size() > size) {
      throw std::invalid_argument(what + ": tensor " + t.name + " does not lie within the " +
                                  std::to_string(size) + " values given");
    }
  }
}

template <class T>
void WriteTensors(const h5::Group& g, const std::vector<nn::ParameterTensor>& tensors,
                  const nn::Vector<T>& flat) {
  CheckTensorsFit(tensors, flat.size(), "CheckpointWriter");
  for (const nn::ParameterTensor& t : tensors) {
    g.Write<T>(t.name, ToRowMajor(flat.data(), t), h5::Shape(t.shape.begin(), t.shape.end()));
  }
  g.SetIntAttribute("num_values", flat.size());
}

nn::Index TotalSize(const std::vector<nn::ParameterTensor>& tensors) {
  nn::Index n = 0;
  for (const nn::ParameterTensor& t : tensors) n = std::max(n, t.offset + t.size());
  return n;
}

// Reads the tensors of group `path` into *flat, checking names and shapes against `tensors`.
template <class T>
void ReadTensors(const h5::File& file, const std::string& path, const std::string& what,
                 const std::vector<nn::ParameterTensor>& tensors, nn::Vector<T>* flat) {
  const std::string& f = file.file_path();
  if (!file.HasGroup(path)) {
    const std::string parent = path.substr(0, path.rfind('/'));
    const std::vector<std::string> have =
        file.HasGroup(parent) ? file.OpenGroup(parent).ListGroups() : std::vector<std::string>{};
    Fail(f, path,
         "no such " + what + " in the checkpoint (it has: " + Join(have) + "); written for another policy?");
  }
  const h5::Group g = file.OpenGroup(path);
  const std::vector<std::string> stored = g.ListDatasets();
  std::set<std::string> expected_names;
  for (const nn::ParameterTensor& t : tensors) expected_names.insert(t.name);
  for (const std::string& name : stored) {
    if (expected_names.count(name) == 0) {
      Fail(f, g.path() + "/" + name,
           "the checkpoint has this tensor but the network does not (network tensors: " +
               Join(std::vector<std::string>(expected_names.begin(), expected_names.end())) +
               "); written with a different config?");
    }
  }
  flat->setZero(TotalSize(tensors));
  for (const nn::ParameterTensor& t : tensors) {
    const std::string object = g.path() + "/" + t.name;
    if (std::find(stored.begin(), stored.end(), t.name) == stored.end()) {
      Fail(f, object,
           "missing tensor (the network expects shape " + nn::ShapeString(t.shape) +
               "; the checkpoint has: " + Join(stored) + "); written with a different config?");
    }
    const h5::DatasetInfo info = g.Info(t.name);
    if (info.shape != h5::Shape(t.shape.begin(), t.shape.end())) {
      Fail(f, object,
           "shape " + h5::ShapeToString(info.shape) + " in the checkpoint, but the network expects " +
               nn::ShapeString(t.shape) + ": written with a different config?");
    }
    if (info.dtype == h5::DType::kFloat32) {
      const std::vector<float> rows = g.Read<float>(t.name).data;
      CheckFinite<T>(f, object, rows, t);
      FromRowMajor(rows, t, flat->data());
    } else if (info.dtype == h5::DType::kFloat64) {
      const std::vector<double> rows = g.Read<double>(t.name).data;
      CheckFinite<T>(f, object, rows, t);
      FromRowMajor(rows, t, flat->data());
    } else {
      Fail(f, object,
           std::string("tensor has element type ") + h5::DTypeName(info.dtype) +
               ", expected float32 or float64");
    }
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------------
// CheckpointWriter

CheckpointWriter::CheckpointWriter(const std::string& path) : path_(path), out_(path) {
  file_.emplace(h5::File::CreateInMemory(path));  // written to out_ by Commit
  file_->SetStringAttribute("format", kFormat);
  file_->SetIntAttribute("format_version", kCheckpointFormatVersion);
}

// Without Commit, out_ removes the temporary file after file_ has closed it (members are destroyed in
// reverse order).
CheckpointWriter::~CheckpointWriter() = default;

h5::File& CheckpointWriter::file() {
  if (!file_.has_value()) throw std::logic_error("CheckpointWriter: already committed (" + path_ + ")");
  return *file_;
}

void CheckpointWriter::SetMetadata(const std::string& key, const std::string& value) {
  file().WriteString("metadata/" + key, value);
}

template <class T>
void CheckpointWriter::WriteParameters(const std::string& name,
                                       const std::vector<nn::ParameterTensor>& tensors,
                                       const nn::Vector<T>& flat) {
  WriteTensors(file().CreateGroup("networks/" + name), tensors, flat);
}

template <class T>
void CheckpointWriter::WriteAdam(const std::string& name, const std::vector<nn::ParameterTensor>& tensors,
                                 const nn::Adam<T>& adam) {
  const h5::Group g = file().CreateGroup("optimizers/" + name);
  g.SetIntAttribute("step", adam.step());
  g.SetStringAttribute("kind", EnumName(adam.config().kind));
  WriteTensors(g.CreateGroup("m"), tensors, adam.first_moment());
  WriteTensors(g.CreateGroup("v"), tensors, adam.second_moment());
}

template <class T>
void CheckpointWriter::WriteEma(const std::string& name, const std::vector<nn::ParameterTensor>& tensors,
                                const nn::Ema<T>& ema) {
  const h5::Group g = file().CreateGroup("ema/" + name);
  g.SetIntAttribute("optimization_step", ema.optimization_step());
  WriteTensors(g, tensors, ema.weights());
}

void CheckpointWriter::WriteNormalizer(const std::string& name, const nn::Normalizer& normalizer) {
  const h5::Group g = file().CreateGroup("normalizers/" + name);
  g.SetStringAttribute("kind", EnumName(normalizer.kind()));
  const h5::Shape shape = {static_cast<int64_t>(normalizer.dim())};
  g.Write<double>("scale", normalizer.scale().data(), shape);
  g.Write<double>("offset", normalizer.offset().data(), shape);
}

void CheckpointWriter::Commit() {
  file();  // throws if already committed
  const std::string image = file_->CloseToImage();
  file_.reset();
  out_.Write(image);
  out_.Commit();
}

// ---------------------------------------------------------------------------------------------------
// CheckpointReader

CheckpointReader::CheckpointReader(const std::string& path) : path_(path), file_(h5::File::Open(path)) {
  if (!file_.HasAttribute("format") || file_.GetStringAttribute("format") != kFormat) {
    Fail(path_, "/",
         std::string("not a difftop checkpoint (no attribute format = '") + kFormat +
             "'): is it a demonstration or results file?");
  }
  if (!file_.HasAttribute("format_version"))
    Fail(path_, "/", "checkpoint without a format_version attribute");
  const int64_t version = file_.GetIntAttribute("format_version");
  if (version != kCheckpointFormatVersion) {
    Fail(path_, "/",
         "checkpoint format version " + std::to_string(version) + ", but this build reads version " +
             std::to_string(kCheckpointFormatVersion) +
             (version > kCheckpointFormatVersion ? ": written by a newer difftop; update this build"
                                                 : ": written by an older difftop; re-train or convert it"));
  }
}

bool CheckpointReader::HasMetadata(const std::string& key) const {
  return file_.HasDataset("metadata/" + key);
}

std::string CheckpointReader::GetMetadata(const std::string& key) const {
  if (!HasMetadata(key)) {
    const std::vector<std::string> have =
        file_.HasGroup("metadata") ? file_.OpenGroup("metadata").ListDatasets() : std::vector<std::string>{};
    Fail(path_, "/metadata/" + key, "no such metadata entry (the checkpoint has: " + Join(have) + ")");
  }
  return file_.ReadString("metadata/" + key);
}

std::vector<std::string> CheckpointReader::ListNetworks() const {
  return file_.HasGroup("networks") ? file_.OpenGroup("networks").ListGroups() : std::vector<std::string>{};
}

template <class T>
void CheckpointReader::ReadParameters(const std::string& name,
                                      const std::vector<nn::ParameterTensor>& tensors,
                                      nn::Vector<T>* flat) const {
  ReadTensors(file_, "/networks/" + name, "network", tensors, flat);
}

template <class T>
void CheckpointReader::ReadNetwork(const std::string& name, nn::Sequential<T>* net) const {
  nn::Vector<T> flat;
  ReadParameters(name, net->parameter_tensors(), &flat);
  net->set_parameters(flat);
}

template <class T>
void CheckpointReader::ReadAdam(const std::string& name, const std::vector<nn::ParameterTensor>& tensors,
                                nn::Adam<T>* adam) const {
  const std::string path = "/optimizers/" + name;
  nn::Vector<T> m, v;
  ReadTensors(file_, path + "/m", "optimizer state", tensors, &m);
  ReadTensors(file_, path + "/v", "optimizer state", tensors, &v);
  const h5::Group g = file_.OpenGroup(path);
  if (g.GetStringAttribute("kind") != EnumName(adam->config().kind)) {
    Fail(path_, path,
         "optimizer kind '" + g.GetStringAttribute("kind") + "' in the checkpoint, but the config says '" +
             EnumName(adam->config().kind) + "'");
  }
  adam->SetState(g.GetIntAttribute("step"), m, v);
}

template <class T>
void CheckpointReader::ReadEma(const std::string& name, const std::vector<nn::ParameterTensor>& tensors,
                               nn::Ema<T>* ema) const {
  const std::string path = "/ema/" + name;
  nn::Vector<T> w;
  ReadTensors(file_, path, "EMA", tensors, &w);
  ema->SetState(file_.OpenGroup(path).GetIntAttribute("optimization_step"), w);
}

nn::Normalizer CheckpointReader::ReadNormalizer(const std::string& name) const {
  const std::string path = "/normalizers/" + name;
  if (!file_.HasGroup(path)) {
    const std::vector<std::string> have = file_.HasGroup("normalizers")
                                              ? file_.OpenGroup("normalizers").ListGroups()
                                              : std::vector<std::string>{};
    Fail(path_, path, "no such normalizer in the checkpoint (it has: " + Join(have) + ")");
  }
  const h5::Group g = file_.OpenGroup(path);
  const h5::Array<double> scale = g.Read<double>("scale"), offset = g.Read<double>("offset");
  if (scale.shape.size() != 1 || offset.shape != scale.shape) {
    Fail(path_, path,
         "scale " + h5::ShapeToString(scale.shape) + " and offset " + h5::ShapeToString(offset.shape) +
             " must be vectors of one length");
  }
  const std::string kind_name = g.GetStringAttribute("kind");
  const std::optional<nn::Normalizer::Kind> kind = ParseEnum<nn::Normalizer::Kind>(kind_name);
  if (!kind) {
    Fail(path_, path,
         "unknown normalizer kind '" + kind_name +
             "' (valid: " + yaml_internal::JoinKeys(EnumNames<nn::Normalizer::Kind>()) + ")");
  }
  try {
    return nn::Normalizer::FromScaleOffset(
        *kind, Eigen::Map<const Eigen::VectorXd>(scale.data.data(), scale.shape[0]),
        Eigen::Map<const Eigen::VectorXd>(offset.data.data(), offset.shape[0]));
  } catch (const std::invalid_argument& e) {
    Fail(path_, path, e.what());
  }
}

#define DIFFTOP_CHECKPOINT_INSTANTIATE(T)                                                                   \
  template void CheckpointWriter::WriteParameters<T>(                                                       \
      const std::string&, const std::vector<nn::ParameterTensor>&, const nn::Vector<T>&);                   \
  template void CheckpointWriter::WriteAdam<T>(const std::string&, const std::vector<nn::ParameterTensor>&, \
                                               const nn::Adam<T>&);                                         \
  template void CheckpointWriter::WriteEma<T>(const std::string&, const std::vector<nn::ParameterTensor>&,  \
                                              const nn::Ema<T>&);                                           \
  template void CheckpointReader::ReadParameters<T>(                                                        \
      const std::string&, const std::vector<nn::ParameterTensor>&, nn::Vector<T>*) const;                   \
  template void CheckpointReader::ReadNetwork<T>(const std::string&, nn::Sequential<T>*) const;             \
  template void CheckpointReader::ReadAdam<T>(const std::string&, const std::vector<nn::ParameterTensor>&,  \
                                              nn::Adam<T>*) const;                                          \
  template void CheckpointReader::ReadEma<T>(const std::string&, const std::vector<nn::ParameterTensor>&,   \
                                             nn::Ema<T>*) const;
DIFFTOP_CHECKPOINT_INSTANTIATE(float)
DIFFTOP_CHECKPOINT_INSTANTIATE(double)
#undef DIFFTOP_CHECKPOINT_INSTANTIATE

}  // namespace difftop
