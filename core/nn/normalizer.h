#pragma once
/// Per-dimension affine normalization of data columns: y = x * scale + offset, fitted on a data set.
///  - min/max: maps [min_i, max_i] to [-1, 1] (Diffusion Policy's "limits" normalizer). A dimension whose
///    range is below range_eps maps to 0 (scale 1, offset -center) instead of dividing by ~0.
///  - mean/std: y = (x - mean_i) / max(std_i, std_eps) (population std).
///  - identity: y = x.
/// Statistics are double; Normalize / Unnormalize work on float or double columns (one column per
/// sample). Saved in checkpoints (core/checkpoint.h) as the vectors scale and offset plus the kind.

#include <string>

#include "core/nn/layer.h"
#include "core/yaml_io.h"

namespace difftop::nn {

class Normalizer {
 public:
  enum class Kind { kIdentity, kMinMax, kMeanStd };

  Normalizer() = default;
  /// Identity on `dim` rows.
  static Normalizer Identity(Index dim);
  /// Fit on data: dim x N, one column per sample (N >= 1).
  static Normalizer FitMinMax(const Eigen::MatrixXd& data, double range_eps = 1e-4);
  static Normalizer FitMeanStd(const Eigen::MatrixXd& data, double std_eps = 1e-6);
  /// From stored scale and offset (checkpoints); throws std::invalid_argument on a size mismatch or a
  /// zero scale.
  static Normalizer FromScaleOffset(Kind kind, const Eigen::VectorXd& scale, const Eigen::VectorXd& offset);

  /// y = x * scale + offset per row; X has dim() rows. Throws std::invalid_argument on a row mismatch.
  template <class T>
  Matrix<T> Normalize(const Matrix<T>& X) const;
  /// x = (y - offset) / scale.
  template <class T>
  Matrix<T> Unnormalize(const Matrix<T>& Y) const;

  Kind kind() const { return kind_; }
  Index dim() const { return scale_.size(); }
  const Eigen::VectorXd& scale() const { return scale_; }
  const Eigen::VectorXd& offset() const { return offset_; }

 private:
  Kind kind_ = Kind::kIdentity;
  Eigen::VectorXd scale_, offset_;
};

/// The kinds' names, "identity", "min_max", "mean_std" (config fields of this type read and write them;
/// EnumName / ParseEnum convert in code).
DIFFTOP_ENUM_NAMES(Normalizer::Kind, {Normalizer::Kind::kIdentity, "identity"},
                   {Normalizer::Kind::kMinMax, "min_max"}, {Normalizer::Kind::kMeanStd, "mean_std"})

}  // namespace difftop::nn
