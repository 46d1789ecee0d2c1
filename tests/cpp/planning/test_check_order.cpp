// The coarse-to-fine order of a motion's collision checks (every motion of every planner).
#include <gtest/gtest.h>

#include <cstddef>
#include <random>
#include <vector>

#include "../../../cpp/src/planning/check_order.hpp"

using sylva::planning::detail::allOfCoarseToFine;

TEST(CheckOrder, VisitsEveryIndexOnceWhenAllPass) {
  for (std::size_t n : {0u, 1u, 5u, 8u, 9u, 63u, 400u}) {
    for (std::size_t stride : {1u, 3u, 8u, 1000u}) {
      std::vector<int> seen(n, 0);
      EXPECT_TRUE(allOfCoarseToFine(n, stride, [&](std::size_t i) {
        ++seen.at(i);
        return true;
      }));
      for (std::size_t i = 0; i < n; ++i) EXPECT_EQ(seen[i], 1) << "n " << n << " stride " << stride << " i " << i;
    }
  }
}

TEST(CheckOrder, SameVerdictAsAnInOrderScan) {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 500; ++trial) {
    const std::size_t n = std::uniform_int_distribution<std::size_t>(1, 300)(rng);
    std::vector<bool> blocked(n, false);
    const int k = std::uniform_int_distribution<int>(0, 3)(rng);
    for (int j = 0; j < k; ++j) blocked[std::uniform_int_distribution<std::size_t>(0, n - 1)(rng)] = true;
    bool in_order = true;
    for (std::size_t i = 0; i < n; ++i) in_order = in_order && !blocked[i];
    EXPECT_EQ(allOfCoarseToFine(n, 8, [&](std::size_t i) { return !blocked[i]; }), in_order);
  }
}

TEST(CheckOrder, ABlockedStretchFailsAfterFewChecks) {
  // 400 samples (a 20 m curve at 0.05 m), blocked from sample 240 to 320 (a trunk inside the
  // footprint for 4 m of travel): an in-order scan needs 241 checks, the coarse pass 31.
  std::size_t calls = 0;
  EXPECT_FALSE(allOfCoarseToFine(400, 8, [&](std::size_t i) {
    ++calls;
    return i < 240 || i >= 320;
  }));
  EXPECT_LE(calls, 400u / 8u);
}
