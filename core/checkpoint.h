#pragma once
/// Checkpoint files (HDF5, see core/h5.h): named parameter tensors of networks, optimizer state, EMA
/// weights, normalization statistics and string metadata, readable from Python (h5py) as
/// torch-shaped arrays.
///
/// Layout (format "difftop-checkpoint", version kCheckpointFormatVersion):
///   /                       attributes format = "difftop-checkpoint", format_version = 1
///   /metadata/<key>         text (e.g. policy_kind, config_yaml: the resolved config)
///   /networks/<net>/<tensor>  float32 / float64, logical shape, row-major (e.g. "0.weight" (256, 36))
///   /optimizers/<name>/{m,v}/<tensor>, attribute step   Adam moments per tensor
///   /ema/<name>/<tensor>, attribute optimization_step
///   /normalizers/<name>/{scale,offset} float64 (dim,), attribute kind
///
///   CheckpointWriter w("run/ckpt.h5");
///   w.SetMetadata("policy_kind", "difftop");
///   w.SetMetadata("config_yaml", ToYaml(config));
///   w.WriteNetwork("dynamics", dynamics);
///   w.WriteAdam("dynamics", dynamics.parameter_tensors(), adam);
///   w.Commit();                                  // atomic: written to a temporary file, then renamed
///
///   CheckpointReader r("run/ckpt.h5");           // checks format and version
///   r.ReadNetwork("dynamics", &dynamics);        // checks every tensor's name and shape
///
/// Errors: a missing or foreign file, an unknown format or version, a missing network or tensor, a shape
/// mismatch or an extra tensor throw difftop::DataError "<file>: <object path>: ..." naming the
/// tensor, the expected and found shapes and the likely cause. A tensor holding a NaN or infinite value
/// (as the network's scalar type) is refused the same way, naming the tensor and the value's index.
/// Values: tensors are written in the network's scalar type and may be read into float or double networks.

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/atomic_file.h"
#include "core/h5.h"
#include "core/nn/normalizer.h"
#include "core/nn/optim.h"
#include "core/nn/sequential.h"

namespace difftop {

inline constexpr int64_t kCheckpointFormatVersion = 1;

class CheckpointWriter {
 public:
  /// Starts writing `path`: the file is built in memory (h5::File::CreateInMemory) and Commit writes it to
  /// a unique temporary file beside `path` and renames it (core/atomic_file.h). DataError if the
  /// directory does not exist or is not writable.
  explicit CheckpointWriter(const std::string& path);
  /// Without Commit(), removes the temporary file and leaves `path` untouched.
  ~CheckpointWriter();
  CheckpointWriter(const CheckpointWriter&) = delete;
  CheckpointWriter& operator=(const CheckpointWriter&) = delete;

  void SetMetadata(const std::string& key, const std::string& value);
  /// Parameters as tensors: `tensors` name slices of `flat` (see nn::ParameterTensor).
  template <class T>
  void WriteParameters(const std::string& name, const std::vector<nn::ParameterTensor>& tensors,
                       const nn::Vector<T>& flat);
  template <class T>
  void WriteNetwork(const std::string& name, const nn::Sequential<T>& net) {
    WriteParameters(name, net.parameter_tensors(), net.parameters());
  }
  /// Adam's moments laid out like the parameters they belong to, and its step.
  template <class T>
  void WriteAdam(const std::string& name, const std::vector<nn::ParameterTensor>& tensors,
                 const nn::Adam<T>& adam);
  template <class T>
  void WriteEma(const std::string& name, const std::vector<nn::ParameterTensor>& tensors,
                const nn::Ema<T>& ema);
  void WriteNormalizer(const std::string& name, const nn::Normalizer& normalizer);

  /// Closes the file, flushes it to disk and renames it to `path` (replacing an existing file). Further
  /// writes are errors.
  void Commit();

 private:
  h5::File& file();
  std::string path_;
  AtomicFile out_;  // the temporary file and its rename
  std::optional<h5::File> file_;
};

class CheckpointReader {
 public:
  /// Opens `path` and checks format and version (DataError otherwise).
  explicit CheckpointReader(const std::string& path);

  const std::string& path() const { return path_; }
  bool HasMetadata(const std::string& key) const;
  /// DataError if missing.
  std::string GetMetadata(const std::string& key) const;
  /// Names of the stored networks / normalizers.
  std::vector<std::string> ListNetworks() const;

  /// Fills *flat (resized to the tensors' total size) from the stored tensors of `name`, checking that
  /// the stored set of tensors and each shape equal `tensors`.
  template <class T>
  void ReadParameters(const std::string& name, const std::vector<nn::ParameterTensor>& tensors,
                      nn::Vector<T>* flat) const;
  template <class T>
  void ReadNetwork(const std::string& name, nn::Sequential<T>* net) const;
  template <class T>
  void ReadAdam(const std::string& name, const std::vector<nn::ParameterTensor>& tensors,
                nn::Adam<T>* adam) const;
  template <class T>
  void ReadEma(const std::string& name, const std::vector<nn::ParameterTensor>& tensors,
               nn::Ema<T>* ema) const;
  nn::Normalizer ReadNormalizer(const std::string& name) const;

 private:
  std::string path_;
  h5::File file_;
};

}  // namespace difftop
