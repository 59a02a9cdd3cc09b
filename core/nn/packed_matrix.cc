#include "core/nn/packed_matrix.h"

#include <stdexcept>
#include <string>

// The kernels below are Eigen's internal GEMM building blocks; their interface is that of Eigen 3.4
// (Debian 12 ships 3.4.0).
static_assert(EIGEN_VERSION_AT_LEAST(3, 4, 0) && !EIGEN_VERSION_AT_LEAST(3, 5, 0),
              "PackedMatrix uses Eigen 3.4's internal GEMM kernels; check their interface before upgrading");

namespace difftop::nn {
namespace {

template <class T>
struct Kernels {
  using Traits = Eigen::internal::gebp_traits<T, T>;
  using LhsMapper = Eigen::internal::const_blas_data_mapper<T, Index, Eigen::ColMajor>;
  using RhsMapper = Eigen::internal::const_blas_data_mapper<T, Index, Eigen::ColMajor>;
  using ResMapper = Eigen::internal::blas_data_mapper<T, Index, Eigen::ColMajor, Eigen::Unaligned, 1>;
  using PackLhs = Eigen::internal::gemm_pack_lhs<T, Index, LhsMapper, Traits::mr, Traits::LhsProgress,
                                                 typename Traits::LhsPacket4Packing, Eigen::ColMajor>;
  using LhsRowMajorMapper = Eigen::internal::const_blas_data_mapper<T, Index, Eigen::RowMajor>;
  using PackLhsRowMajor = Eigen::internal::gemm_pack_lhs<T, Index, LhsRowMajorMapper, Traits::mr, Traits::LhsProgress,
                                                         typename Traits::LhsPacket4Packing, Eigen::RowMajor>;
  using PackRhs = Eigen::internal::gemm_pack_rhs<T, Index, RhsMapper, Traits::nr, Eigen::ColMajor>;
  using Gebp = Eigen::internal::gebp_kernel<T, T, Index, ResMapper, Traits::mr, Traits::nr, false, false>;
};

}  // namespace

namespace {

void CheckPackShape(Index rows, Index cols) {
  if (rows < 1 || cols < 1) {
    throw std::invalid_argument("PackedMatrix::Pack: dimensions must be positive, got " + std::to_string(rows) +
                                " x " + std::to_string(cols));
  }
}

}  // namespace

template <class T>
void PackedMatrix<T>::Pack(const T* data, Index rows, Index cols) {
  Pack(data, rows, cols, rows);
}

template <class T>
void PackedMatrix<T>::Pack(const T* data, Index rows, Index cols, Index stride) {
  CheckPackShape(rows, cols);
  rows_ = rows;
  depth_ = cols;
  lhs_.resize(rows * cols);
  typename Kernels<T>::PackLhs pack;
  pack(lhs_.data(), typename Kernels<T>::LhsMapper(data, stride), cols, rows);
}

template <class T>
void PackedMatrix<T>::PackTransposed(const T* data, Index rows, Index cols, Index stride) {
  CheckPackShape(rows, cols);
  rows_ = cols;
  depth_ = rows;
  lhs_.resize(rows * cols);
  // The transpose of a column-major block is row-major with the same stride.
  typename Kernels<T>::PackLhsRowMajor pack;
  pack(lhs_.data(), typename Kernels<T>::LhsRowMajorMapper(data, stride), rows, cols);
}

template <class T>
void PackedMatrix<T>::Multiply(const Eigen::Ref<const Matrix<T>>& X, Matrix<T>* Y) const {
  Y->setZero(rows_, X.cols());
  MultiplyAdd(X, Y);
}

template <class T>
void PackedMatrix<T>::MultiplyAdd(const Eigen::Ref<const Matrix<T>>& X, Matrix<T>* Y) const {
  if (empty() || X.rows() != depth_ || X.cols() < 1) {
    throw std::invalid_argument("PackedMatrix::Multiply: expected X with " + std::to_string(depth_) +
                                " rows and at least one column, got " + std::to_string(X.rows()) + " x " +
                                std::to_string(X.cols()) + (empty() ? " (nothing packed)" : ""));
  }
  const Index n = X.cols();
  if (Y->rows() != rows_ || Y->cols() != n) {
    throw std::invalid_argument("PackedMatrix::MultiplyAdd: Y must be " + std::to_string(rows_) + " x " +
                                std::to_string(n) + ", got " + std::to_string(Y->rows()) + " x " +
                                std::to_string(Y->cols()));
  }
  MultiplyAdd(X, Y->data(), rows_);
}

template <class T>
void PackedMatrix<T>::MultiplyAdd(const Eigen::Ref<const Matrix<T>>& X, T* y, Index y_stride) const {
  if (empty() || X.rows() != depth_ || X.cols() < 1 || y_stride < rows_) {
    throw std::invalid_argument("PackedMatrix::MultiplyAdd: expected X with " + std::to_string(depth_) +
                                " rows and at least one column and an output stride of at least " +
                                std::to_string(rows_) + ", got " + std::to_string(X.rows()) + " x " +
                                std::to_string(X.cols()) + " and stride " + std::to_string(y_stride) +
                                (empty() ? " (nothing packed)" : ""));
  }
  const Index n = X.cols();
  if (rhs_.size() < depth_ * n) rhs_.resize(depth_ * n);
  typename Kernels<T>::PackRhs pack;
  pack(rhs_.data(), typename Kernels<T>::RhsMapper(X.data(), X.outerStride()), depth_, n);
  typename Kernels<T>::Gebp gebp;
  gebp(typename Kernels<T>::ResMapper(y, y_stride), lhs_.data(), rhs_.data(), rows_, depth_, n, T(1));
}

template class PackedMatrix<float>;
template class PackedMatrix<double>;

}  // namespace difftop::nn
