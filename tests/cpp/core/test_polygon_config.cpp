#include <gtest/gtest.h>

#include "sylva/core/config.hpp"
#include "sylva/core/error.hpp"
#include "sylva/core/polygon.hpp"

using namespace sylva;

TEST(Polygon2, ContainsAndArea) {
  const Polygon2 r = Polygon2::rectangle(4.0, 2.0);
  EXPECT_NEAR(r.area(), 8.0, 1e-12);
  EXPECT_TRUE(r.contains({1.9, 0.9}));
  EXPECT_TRUE(r.contains({2.0, 0.0}));  // on the edge
  EXPECT_FALSE(r.contains({2.1, 0.0}));
  const Polygon2 moved = r.transformed(Pose2(10, 0, M_PI / 2));
  EXPECT_TRUE(moved.contains({10.0, 1.9}));
  EXPECT_FALSE(moved.contains({11.9, 0.0}));
}

TEST(Polygon2, ValidateRejectsDegenerate) {
  EXPECT_THROW(Polygon2({{0, 0}, {1, 1}}).validate(), InvalidArgument);
  EXPECT_THROW(Polygon2({{0, 0}, {1, 1}, {2, 2}}).validate(), InvalidArgument);
  EXPECT_NO_THROW(Polygon2::circle({0, 0}, 1.0).validate());
}

namespace {
struct Inner {
  int count = 3;
  void visitFields(FieldVisitor& v) { v.field("count", count); }
  void validate() const {}
};
struct Outer {
  double resolution_m = 0.1;
  std::string name = "a";
  std::vector<double> weights{0.8, 0.2};
  bool flag = false;
  Inner inner;
  void visitFields(FieldVisitor& v) {
    v.field("resolution_m", resolution_m);
    v.field("name", name);
    v.field("weights", weights);
    v.field("flag", flag);
    v.nested("inner", inner);
  }
  void validate() const { require(resolution_m > 0, "Outer.resolution_m must be > 0"); }
};
}  // namespace

TEST(Config, YamlRoundTrip) {
  Outer o;
  o.resolution_m = 0.25;
  o.name = "forest";
  o.weights = {1.0, 2.5, 3.0};
  o.flag = true;
  o.inner.count = 7;
  const Outer back = configFromYaml<Outer>(configToYaml(o));
  EXPECT_EQ(back.resolution_m, 0.25);
  EXPECT_EQ(back.name, "forest");
  EXPECT_EQ(back.weights, o.weights);
  EXPECT_TRUE(back.flag);
  EXPECT_EQ(back.inner.count, 7);
}

TEST(Config, MissingKeysKeepDefaults) {
  const Outer o = configFromYaml<Outer>("name: x\n");
  EXPECT_EQ(o.resolution_m, 0.1);
  EXPECT_EQ(o.name, "x");
}

TEST(Config, UnknownKeyWrongTypeAndValidateAreErrors) {
  try {
    configFromYaml<Outer>("inner:\n  cuont: 3\n", "my.yaml");
    FAIL() << "unknown key accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("inner.cuont"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("my.yaml"), std::string::npos) << e.what();
  }
  EXPECT_THROW(configFromYaml<Outer>("resolution_m: abc\n"), InvalidArgument);
  EXPECT_THROW(configFromYaml<Outer>("resolution_m: -1\n"), InvalidArgument);
  EXPECT_THROW(configFromYaml<Outer>("[1, 2]\n"), InvalidArgument);
  EXPECT_THROW(configFromYaml<Outer>("a: [\n"), InvalidArgument);
}
