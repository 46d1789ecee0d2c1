#include <gtest/gtest.h>

#include <cmath>

#include "sylva/core/error.hpp"
#include "sylva/core/point_cloud.hpp"

using namespace sylva;

namespace {
PointCloud makeCloud(int n) {
  PointMatrix m(n, 3);
  for (int i = 0; i < n; ++i) m.row(i) << i, 2 * i, 3 * i;
  PointCloud c(m);
  c.intensity.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) c.intensity[static_cast<std::size_t>(i)] = static_cast<float>(i);
  return c;
}
}  // namespace

TEST(PointCloud, SelectKeepsAttributesAligned) {
  const PointCloud c = makeCloud(5);
  const PointCloud s = c.select(std::vector<std::size_t>{4, 1});
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s.point(0).x(), 4.0);
  EXPECT_EQ(s.intensity[1], 1.0f);
  EXPECT_FALSE(s.hasTimestamp());
}

TEST(PointCloud, SelectRejectsBadMaskAndIndex) {
  const PointCloud c = makeCloud(3);
  EXPECT_THROW(c.select(std::vector<bool>{true}), InvalidArgument);
  EXPECT_THROW(c.select(std::vector<std::size_t>{3}), InvalidArgument);
}

TEST(PointCloud, ValidateFindsBadAttributeLengthAndNaN) {
  PointCloud c = makeCloud(3);
  c.timestamp = {1.0};
  EXPECT_THROW(c.validate("cloud"), InvalidArgument);
  c.timestamp.clear();
  c.xyz()(1, 2) = std::nan("");
  EXPECT_THROW(c.validate("cloud"), InvalidArgument);
}

TEST(PointCloud, AppendReconcilesOriginsAndAttributes) {
  PointCloud a = makeCloud(2);
  a.setOrigin({100, 0, 0});
  PointCloud b(PointMatrix::Zero(1, 3));
  b.setOrigin({101, 0, 0});
  b.timestamp = {5.0};
  a.append(b);
  ASSERT_EQ(a.size(), 3u);
  EXPECT_DOUBLE_EQ(a.point(2).x(), 1.0);  // 101 + 0 - 100
  ASSERT_EQ(a.timestamp.size(), 3u);
  EXPECT_EQ(a.timestamp[0], 0.0);
  EXPECT_EQ(a.timestamp[2], 5.0);
  EXPECT_EQ(a.intensity.size(), 3u);
}
