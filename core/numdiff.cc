#include "core/numdiff.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <ostream>
#include <sstream>
#include <stdexcept>

namespace difftop::numdiff {
namespace {

std::string Shape(Index rows, Index cols) { return std::to_string(rows) + "x" + std::to_string(cols); }

}  // namespace

double RelativeStep(double x) {
  return std::cbrt(std::numeric_limits<double>::epsilon()) * std::max(1.0, std::abs(x));
}

double StepAt(double x, const Options& options) { return options.step > 0 ? options.step : RelativeStep(x); }

Eigen::VectorXd GradientOf(const std::function<double(const Eigen::VectorXd&)>& f, const Eigen::VectorXd& x,
                           const Options& options) {
  Eigen::VectorXd y = x;
  return Gradient(
      &y, [&] { return f(y); }, options);
}

Eigen::MatrixXd Jacobian(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
                         const Eigen::VectorXd& x, const Options& options) {
  Eigen::MatrixXd J;
  Eigen::VectorXd y = x;
  for (Index j = 0; j < x.size(); ++j) {
    const double x0 = x[j], h = StepAt(x0, options);
    y[j] = x0 + h;
    const Eigen::VectorXd fp = f(y);
    y[j] = x0 - h;
    const Eigen::VectorXd fm = f(y);
    y[j] = x0;
    if (j == 0) J.resize(fp.size(), x.size());
    if (fp.size() != J.rows() || fm.size() != J.rows()) {
      throw std::invalid_argument("numdiff::Jacobian: f returned " + std::to_string(fp.size()) + " and " +
                                  std::to_string(fm.size()) + " values for coordinate " + std::to_string(j) +
                                  ", expected " + std::to_string(J.rows()) + " every time");
    }
    J.col(j) = (fp - fm) / (2 * h);
  }
  return J;
}

double DirectionStep(const Eigen::Ref<const Eigen::MatrixXd>& x, const Options& options) {
  if (options.step > 0) return options.step;
  return RelativeStep(x.size() > 0 ? x.cwiseAbs().maxCoeff() : 0.0);
}

Eigen::MatrixXd Jvp(const std::function<Eigen::MatrixXd(const Eigen::MatrixXd&)>& f, const Eigen::MatrixXd& x,
                    const Eigen::MatrixXd& v, const Options& options) {
  if (v.rows() != x.rows() || v.cols() != x.cols()) {
    throw std::invalid_argument("numdiff::Jvp: the direction is " + Shape(v.rows(), v.cols()) +
                                ", expected the point's shape " + Shape(x.rows(), x.cols()));
  }
  const double h = DirectionStep(x, options);
  const Eigen::MatrixXd fp = f(x + h * v);
  const Eigen::MatrixXd fm = f(x - h * v);
  return (fp - fm) / (2 * h);
}

double DirectionalDerivative(const std::function<double(const Eigen::VectorXd&)>& f, const Eigen::VectorXd& x,
                             const Eigen::VectorXd& v, const Options& options) {
  if (v.size() != x.size()) {
    throw std::invalid_argument("numdiff::DirectionalDerivative: the direction has " +
                                std::to_string(v.size()) + " entries, the point " + std::to_string(x.size()));
  }
  const double h = DirectionStep(x, options);
  const double fp = f(x + h * v);
  const double fm = f(x - h * v);
  return (fp - fm) / (2 * h);
}

Comparison Compare(const Eigen::Ref<const Eigen::MatrixXd>& actual,
                   const Eigen::Ref<const Eigen::MatrixXd>& expected, double scale_floor) {
  Comparison c;
  if (actual.rows() != expected.rows() || actual.cols() != expected.cols()) {
    c.error = std::numeric_limits<double>::infinity();
    c.shape_mismatch = Shape(actual.rows(), actual.cols()) + " vs " + Shape(expected.rows(), expected.cols());
    return c;
  }
  if (actual.size() == 0) return c;
  c.scale = std::max(scale_floor, expected.cwiseAbs().maxCoeff());
  double worst = -1.0;
  for (Index j = 0; j < actual.cols(); ++j) {
    for (Index i = 0; i < actual.rows(); ++i) {
      double d = std::abs(actual(i, j) - expected(i, j));
      if (!std::isfinite(d)) d = std::numeric_limits<double>::infinity();
      if (d > worst) {
        worst = d;
        c.row = i;
        c.col = j;
      }
    }
  }
  c.actual = actual(c.row, c.col);
  c.expected = expected(c.row, c.col);
  c.error = std::isfinite(worst) ? worst / c.scale : std::numeric_limits<double>::infinity();
  return c;
}

std::string Comparison::ToString() const {
  std::ostringstream s;
  s.precision(6);
  if (!shape_mismatch.empty()) {
    s << "shape mismatch: actual vs expected " << shape_mismatch;
  } else if (row < 0) {
    s << "empty matrices";
  } else {
    s << "max |actual - expected| / " << scale << " = " << error << " at (" << row << ", " << col
      << "): actual " << actual << ", expected " << expected;
  }
  return s.str();
}

std::ostream& operator<<(std::ostream& out, const Comparison& c) { return out << c.ToString(); }

}  // namespace difftop::numdiff
