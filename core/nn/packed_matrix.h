#pragma once
/// PackedMatrix<T>: a matrix W packed once into the panel layout of Eigen's GEMM kernel, for many
/// products W X with small X.
///
/// Why: Eigen's GEMM packs both operands on every product. For the solver's per-step tangent passes
/// (W 256 x 256, X 256 x K with K = 4 .. 20) repacking W costs about a third of the product itself:
/// perf put gemm_pack_lhs at 16% of a forward solve of the Theseus problem. The weights are constant
/// during a solve, so TrajectoryResidual packs each Linear layer once per parameter version and reuses
/// the panels for every Jacobian pass (Sequential::Tangent with a PackedWeights).
///
///   difftop::nn::PackedMatrix<float> packed;
///   packed.Pack(W.data(), W.rows(), W.cols());   // column-major W
///   packed.Multiply(X, &Y);                      // Y = W X, the same values as Y.noalias() = W * X
///
/// The products use Eigen 3.4's internal kernels (gemm_pack_lhs, gemm_pack_rhs, gebp_kernel, the ones
/// Eigen's own GEMM calls), with the whole depth as one block. Results equal Eigen's GEMM up to the
/// summation order of its depth blocking (tested to float rounding in packed_matrix_test.cc).
///
/// Not thread-safe: Multiply packs X into a member buffer; use one PackedMatrix per thread (as the
/// per-thread TrajectoryResidual does).

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "core/nn/layer.h"

namespace difftop::nn {

template <class T>
class PackedMatrix {
 public:
  /// Packs the rows x cols column-major matrix at `data` (copied; `data` may change afterwards).
  void Pack(const T* data, Index rows, Index cols);
  /// Packs the rows x cols column-major block at `data` whose columns are `stride` apart (a block of a
  /// larger matrix), or its transpose (then rows() = cols, cols() = rows).
  void Pack(const T* data, Index rows, Index cols, Index stride);
  void PackTransposed(const T* data, Index rows, Index cols, Index stride);
  bool empty() const { return rows_ == 0; }
  Index rows() const { return rows_; }
  Index cols() const { return depth_; }
  /// Y = W X; X: cols() x n (any n >= 1). Throws std::invalid_argument on a shape mismatch or if empty.
  void Multiply(const Eigen::Ref<const Matrix<T>>& X, Matrix<T>* Y) const;
  /// Y += W X (the kernel's own form); Y must already be rows() x n.
  void MultiplyAdd(const Eigen::Ref<const Matrix<T>>& X, Matrix<T>* Y) const;
  /// Y += W X into the rows() x X.cols() column-major block at `y` whose columns are `y_stride` apart.
  void MultiplyAdd(const Eigen::Ref<const Matrix<T>>& X, T* y, Index y_stride) const;

 private:
  Index rows_ = 0, depth_ = 0;
  Vector<T> lhs_;          // packed W (Eigen's aligned storage)
  mutable Vector<T> rhs_;  // packed X, resized on demand
};

/// The packed weights of every Linear layer of one network at one parameter version (see
/// Sequential::Pack and Sequential::Tangent). Other layers have an empty entry.
template <class T>
struct PackedWeights {
  uint64_t network_id = 0;         // Sequential id the panels belong to (0: nothing packed)
  uint64_t parameter_version = 0;  // Sequential::parameter_version() when packed
  std::vector<PackedMatrix<T>> layers;
};

extern template class PackedMatrix<float>;
extern template class PackedMatrix<double>;

}  // namespace difftop::nn
