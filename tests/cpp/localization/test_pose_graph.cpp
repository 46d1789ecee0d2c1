// Pose graph: drift removed by loop closures, robust loss against a wrong closure, gauge,
// edge errors, bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "sylva/core/error.hpp"
#include "sylva/localization/pose_graph.hpp"

using namespace sylva;
using namespace sylva::localization;

namespace {

// A closed walk: two laps of a 10 m radius circle, slightly going up and down.
std::vector<Pose3> circleTruth(int n) {
  std::vector<Pose3> t;
  for (int i = 0; i < n; ++i) {
    const double a = 4.0 * M_PI * i / n;
    t.push_back(Pose3::fromRpy({10.0 * std::cos(a), 10.0 * std::sin(a), 0.5 * std::sin(3 * a)}, 0.02 * std::sin(a),
                               0.03 * std::cos(2 * a), a + M_PI / 2));
  }
  return t;
}

PoseGraphMatrix6d info(double sigma_t, double sigma_r) {
  PoseGraphMatrix6d I = PoseGraphMatrix6d::Zero();
  I.diagonal() << Eigen::Vector3d::Constant(1.0 / (sigma_t * sigma_t)), Eigen::Vector3d::Constant(1.0 / (sigma_r * sigma_r));
  return I;
}

Pose3 perturb(const Pose3& p, std::mt19937& rng, double st, double sr, double yaw_bias) {
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Vector3d dt(st * n(rng), st * n(rng), st * n(rng));
  const Eigen::Vector3d dr(sr * n(rng), sr * n(rng), sr * n(rng) + yaw_bias);
  const Eigen::Quaterniond dq(Eigen::AngleAxisd(dr.norm(), dr.norm() > 0 ? Eigen::Vector3d(dr.normalized()) : Eigen::Vector3d::UnitZ()));
  return Pose3(p.translation + dt, p.rotation * dq);
}

struct Built {
  PoseGraph graph;
  std::vector<Pose3> truth;
};

// Odometry edges from noisy relative motions (the initial guess is their chain: it drifts),
// plus loop edges between the two laps (exact relative poses with small noise).
Built buildGraph(bool loops, bool outlier, unsigned seed = 7) {
  Built b;
  const int n = 80;
  b.truth = circleTruth(n);
  std::mt19937 rng(seed);
  Pose3 chain = b.truth[0];
  b.graph.addNode(chain);
  for (int i = 1; i < n; ++i) {
    const Pose3 meas = perturb(b.truth[static_cast<std::size_t>(i - 1)].inverse() * b.truth[static_cast<std::size_t>(i)], rng,
                               0.01, 0.002, 0.004);
    chain = chain * meas;
    b.graph.addNode(chain);
    PoseGraphEdge e;
    e.from = static_cast<std::size_t>(i - 1);
    e.to = static_cast<std::size_t>(i);
    e.measurement = meas;
    e.information = info(0.01, 0.003);
    b.graph.addEdge(e);
  }
  if (loops) {
    for (int i = 0; i < n / 2; i += 4) {
      PoseGraphEdge e;
      e.from = static_cast<std::size_t>(i);
      e.to = static_cast<std::size_t>(i + n / 2);
      e.measurement = perturb(b.truth[e.from].inverse() * b.truth[e.to], rng, 0.005, 0.001, 0.0);
      e.information = info(0.01, 0.003);
      e.loop_closure = true;
      b.graph.addEdge(e);
    }
  }
  if (outlier) {
    PoseGraphEdge e;  // a wrong closure: claims node 10 and node 30 are 1 m apart
    e.from = 10;
    e.to = 30;
    e.measurement = Pose3(Eigen::Vector3d(1.0, 0.0, 0.0), Eigen::Quaterniond::Identity());
    e.information = info(0.01, 0.003);
    e.loop_closure = true;
    b.graph.addEdge(e);
  }
  return b;
}

double ate(const std::vector<Pose3>& est, const std::vector<Pose3>& truth) {
  double s = 0.0;
  for (std::size_t i = 0; i < est.size(); ++i) s += (est[i].translation - truth[i].translation).squaredNorm();
  return std::sqrt(s / static_cast<double>(est.size()));
}

}  // namespace

TEST(PoseGraph, LoopClosuresRemoveDrift) {
  Built b = buildGraph(true, false);
  const double before = ate(b.graph.poses(), b.truth);
  EXPECT_GT(before, 0.5);  // the odometry chain has drifted
  const PoseGraphResult r = b.graph.optimize();
  EXPECT_TRUE(r.converged) << r.message;
  EXPECT_LT(r.final_cost, r.initial_cost);
  const double after = ate(b.graph.poses(), b.truth);
  EXPECT_LT(after, 0.1) << "before " << before;
  EXPECT_LT(after, before / 15.0);
  // Node 0 is the gauge: it did not move.
  EXPECT_LT((b.graph.pose(0).translation - b.truth[0].translation).norm(), 1e-12);
}

TEST(PoseGraph, OdometryOnlyKeepsTheChain) {
  Built b = buildGraph(false, false);
  const std::vector<Pose3> before = b.graph.poses();
  const PoseGraphResult r = b.graph.optimize();
  EXPECT_TRUE(r.converged);
  EXPECT_NEAR(r.final_cost, 0.0, 1e-9);  // a chain is satisfied exactly by its own composition
  for (std::size_t i = 0; i < before.size(); ++i)
    EXPECT_LT((b.graph.pose(i).translation - before[i].translation).norm(), 1e-6);
}

TEST(PoseGraph, RobustLossResistsAWrongClosure) {
  Built robust = buildGraph(true, true);
  robust.graph.optimize();
  Built plain = buildGraph(true, true);
  PoseGraphConfig c;
  c.loop_loss = "none";
  plain.graph.optimize(c);
  const double e_robust = ate(robust.graph.poses(), robust.truth), e_plain = ate(plain.graph.poses(), plain.truth);
  EXPECT_LT(e_robust, 0.08);
  EXPECT_GT(e_plain, 2.0 * e_robust);
  // The wrong edge stands out by its whitened error.
  const std::size_t wrong = robust.graph.edgeCount() - 1;
  EXPECT_GT(robust.graph.edgeError(wrong), 50.0);
  EXPECT_LT(robust.graph.edgeError(wrong - 1), 10.0);
  robust.graph.removeEdges({wrong});
  EXPECT_EQ(robust.graph.edgeCount(), wrong);
}

TEST(PoseGraph, FixedNodeAndRelativeError) {
  PoseGraph g;
  g.addNode(Pose3());
  g.addNode(Pose3::fromRpy({1.5, 0.2, 0.0}, 0.0, 0.0, 0.3));
  PoseGraphEdge e;
  e.from = 0;
  e.to = 1;
  e.measurement = Pose3::fromRpy({1.0, 0.0, 0.0}, 0.0, 0.0, 0.1);
  g.addEdge(e);
  g.setFixed(1);
  g.optimize();
  // Node 1 held, node 0 moved so that T0^-1 T1 equals the measurement.
  EXPECT_NEAR(g.pose(1).translation.x(), 1.5, 1e-12);
  EXPECT_LT(relativePoseError(g.pose(0), g.pose(1), e.measurement).norm(), 1e-6);
  EXPECT_LT(g.edgeError(0), 1e-5);
  // Rotation error is ~ the angle for small errors.
  const Eigen::Matrix<double, 6, 1> r =
      relativePoseError(Pose3(), Pose3::fromRpy({0, 0, 0}, 0, 0, 0.01), Pose3());
  EXPECT_NEAR(r[5], 0.01, 1e-6);
}

TEST(PoseGraph, RejectsBadInput) {
  PoseGraph g;
  g.addNode(Pose3());
  g.addNode(Pose3());
  PoseGraphEdge e;
  e.from = 0;
  e.to = 5;
  EXPECT_THROW(g.addEdge(e), InvalidArgument);
  e.to = 0;
  EXPECT_THROW(g.addEdge(e), InvalidArgument);
  e.to = 1;
  e.information = -PoseGraphMatrix6d::Identity();
  EXPECT_THROW(g.addEdge(e), InvalidArgument);
  e.information = PoseGraphMatrix6d::Identity();
  e.information(0, 1) = 5.0;  // not symmetric
  EXPECT_THROW(g.addEdge(e), InvalidArgument);
  EXPECT_THROW(g.setFixed(3), InvalidArgument);
  PoseGraphConfig c;
  c.loop_loss = "tukey";
  EXPECT_THROW(c.validate(), InvalidArgument);
  Pose3 bad;
  bad.translation.x() = std::nan("");
  EXPECT_THROW(g.addNode(bad), InvalidArgument);
}
