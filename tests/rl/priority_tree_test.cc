// The sum tree of prioritized replay: masses p^alpha, sums and maxima up the tree, Find by cumulative mass,
// zero-mass leaves never found, the tree a function of its leaves alone.
#include "rl/priority_tree.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

namespace difftop {
namespace {

TEST(PriorityTree, HoldsMassesSumsAndTheMaximum) {
  PriorityTree tree(8, 0.5);
  tree.Set(1, 4.0);
  tree.Set(6, 9.0);
  tree.Set(3, 1.0);
  EXPECT_DOUBLE_EQ(tree.mass(1), 2.0);
  EXPECT_DOUBLE_EQ(tree.mass(6), 3.0);
  EXPECT_DOUBLE_EQ(tree.priority(6), 9.0);
  EXPECT_DOUBLE_EQ(tree.total(), 6.0);
  EXPECT_DOUBLE_EQ(tree.max_priority(), 9.0);
  tree.Set(6, 0.0);
  EXPECT_DOUBLE_EQ(tree.total(), 3.0);
  EXPECT_DOUBLE_EQ(tree.max_priority(), 4.0);
}

TEST(PriorityTree, FindWalksTheCumulativeMass) {
  PriorityTree tree(4, 1.0);
  tree.Set(0, 1.0);
  tree.Set(2, 2.0);
  tree.Set(3, 3.0);  // cumulative: [0, 1) -> 0, [1, 3) -> 2, [3, 6) -> 3
  EXPECT_EQ(tree.Find(0.0), 0);
  EXPECT_EQ(tree.Find(0.999), 0);
  EXPECT_EQ(tree.Find(1.0), 2);
  EXPECT_EQ(tree.Find(2.999), 2);
  EXPECT_EQ(tree.Find(3.0), 3);
  EXPECT_EQ(tree.Find(5.999), 3);
  // A draw at (or, through rounding, past) the end lands on the last leaf of positive mass, never on 1.
  EXPECT_EQ(tree.Find(6.0), 3);
  tree.Set(3, 0.0);
  EXPECT_EQ(tree.Find(3.5), 2);
}

TEST(PriorityTree, AlphaZeroGivesEveryPositivePriorityTheSameMass) {
  PriorityTree tree(4, 0.0);
  tree.Set(0, 0.001);
  tree.Set(1, 50.0);
  EXPECT_DOUBLE_EQ(tree.total(), 2.0);
  EXPECT_DOUBLE_EQ(tree.mass(2), 0.0);  // priority 0 has no mass, at alpha 0 too
}

TEST(PriorityTree, IsAFunctionOfItsLeaves) {
  PriorityTree a(16, 0.6), b(16, 0.6);
  for (int i = 0; i < 16; ++i) a.Set(i, 0.1 * (i * 7 % 11));
  a.Set(3, 5.5);
  a.Set(9, 0.0);
  for (int i = 15; i >= 0; --i) b.Set(i, a.priority(i));
  EXPECT_EQ(a.total(), b.total());  // bit for bit
  for (double u = 0.0; u < a.total(); u += 0.01) ASSERT_EQ(a.Find(u), b.Find(u)) << u;
}

TEST(PriorityTree, RejectsBadInput) {
  EXPECT_THROW(PriorityTree(6, 0.5), std::invalid_argument);
  EXPECT_THROW(PriorityTree(8, -0.1), std::invalid_argument);
  PriorityTree tree(8, 0.5);
  EXPECT_THROW(tree.Find(0.0), std::logic_error);
  EXPECT_THROW(tree.Set(8, 1.0), std::out_of_range);
  EXPECT_THROW(tree.Set(0, -1.0), std::invalid_argument);
  EXPECT_THROW(tree.Set(0, std::nan("")), std::invalid_argument);
}

}  // namespace
}  // namespace difftop
