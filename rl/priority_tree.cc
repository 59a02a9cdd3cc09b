#include "rl/priority_tree.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace difftop {

PriorityTree::PriorityTree(int64_t leaves, double alpha) : leaves_(leaves), alpha_(alpha) {
  if (leaves < 1 || (leaves & (leaves - 1)) != 0)
    throw std::invalid_argument("PriorityTree: leaves must be a power of two, got " + std::to_string(leaves));
  if (!(alpha >= 0.0) || !std::isfinite(alpha))
    throw std::invalid_argument("PriorityTree: alpha must be >= 0");
  sum_.assign(2 * leaves, 0.0);
  max_.assign(2 * leaves, 0.0);
}

void PriorityTree::Set(int64_t i, double p) {
  if (i < 0 || i >= leaves_) throw std::out_of_range("PriorityTree::Set: leaf " + std::to_string(i));
  if (!(p >= 0.0) || !std::isfinite(p))
    throw std::invalid_argument("PriorityTree::Set: priority must be finite and >= 0");
  int64_t k = leaves_ + i;
  max_[k] = p;
  sum_[k] = p > 0.0 ? std::pow(p, alpha_) : 0.0;
  for (k /= 2; k >= 1; k /= 2) {
    sum_[k] = sum_[2 * k] + sum_[2 * k + 1];
    max_[k] = std::max(max_[2 * k], max_[2 * k + 1]);
  }
}

int64_t PriorityTree::Find(double u) const {
  if (!(total() > 0.0)) throw std::logic_error("PriorityTree::Find: every mass is zero");
  int64_t k = 1;
  while (k < leaves_) {
    const double left = sum_[2 * k], right = sum_[2 * k + 1];
    // Only ever descend into a child of positive mass: u may reach a boundary through rounding.
    if (left > 0.0 && (u < left || !(right > 0.0))) {
      k = 2 * k;
    } else {
      u -= left;
      k = 2 * k + 1;
    }
  }
  return k - leaves_;
}

}  // namespace difftop
