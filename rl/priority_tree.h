#pragma once
/// The sum tree of prioritized replay (rl/replay_buffer.h): a complete binary tree over a power-of-two
/// number of leaves, each leaf holding a priority p >= 0 and its sampling mass p^alpha; every inner node
/// holds the sum of its children's masses and the maximum of their priorities.
///
///   PriorityTree tree(/*leaves=*/1024, /*alpha=*/0.6);
///   tree.Set(17, 2.5);                                  // O(log n)
///   const int64_t leaf = tree.Find(u * tree.total());   // u in [0, 1): leaf i with probability mass_i /
///   total
///
/// Set recomputes each ancestor from its two children (left + right, max of both), so the tree's values are
/// a function of its leaves alone, whatever the order of the updates: a tree rebuilt from saved leaves is the
/// same tree, bit for bit (a resumed run samples as the uninterrupted one).

#include <cstdint>
#include <vector>

namespace difftop {

class PriorityTree {
 public:
  PriorityTree() = default;
  /// `leaves`: a power of two >= 1; alpha >= 0 (std::invalid_argument otherwise). All priorities start at 0.
  PriorityTree(int64_t leaves, double alpha);

  int64_t leaves() const { return leaves_; }
  double alpha() const { return alpha_; }
  /// Sets leaf `i`'s priority to p (finite, >= 0; mass p^alpha, and mass 0 for p = 0 at any alpha).
  void Set(int64_t i, double p);
  double priority(int64_t i) const { return max_[leaves_ + i]; }
  double mass(int64_t i) const { return sum_[leaves_ + i]; }
  /// Sum of every leaf's mass; the largest priority.
  double total() const { return sum_.empty() ? 0.0 : sum_[1]; }
  double max_priority() const { return max_.empty() ? 0.0 : max_[1]; }
  /// The leaf whose cumulative mass interval [c_i, c_i + mass_i) holds `u` (0 <= u < total()); it always
  /// has a positive mass (rounding at a boundary goes to the positive side). std::logic_error when total()
  /// is 0.
  int64_t Find(double u) const;

 private:
  int64_t leaves_ = 0;
  double alpha_ = 0.0;
  std::vector<double> sum_;  // 2 * leaves: node k's children are 2k and 2k + 1, leaf i is node leaves + i
  std::vector<double> max_;
};

}  // namespace difftop
