// The QP wrapper: the exact fast path (no active inequality) and the ALGLIB path agree.
#include <gtest/gtest.h>

#include <cmath>

#include "../../../cpp/src/control/qp_solver.hpp"

namespace {

using sylva::control::detail::kTerminationUnconstrained;
using sylva::control::detail::QpProblem;
using sylva::control::detail::solveQp;

QpProblem problem() {
  // min 0.5 |x - (1, 2, 3)|^2 with x0 + x1 + x2 = 3.
  QpProblem p;
  p.H = Eigen::Matrix3d::Identity();
  p.g = -Eigen::Vector3d(1.0, 2.0, 3.0);
  p.A_eq = Eigen::RowVector3d(1.0, 1.0, 1.0);
  p.b_eq = Eigen::VectorXd::Constant(1, 3.0);
  return p;
}

TEST(QpSolver, InactiveLimitsTakeTheExactFastPath) {
  QpProblem p = problem();
  p.lb = Eigen::Vector3d::Constant(-10.0);
  p.ub = Eigen::Vector3d::Constant(10.0);
  p.A_in = Eigen::RowVector3d(0.0, 0.0, 1.0);
  p.b_in = Eigen::VectorXd::Constant(1, 5.0);  // x2 <= 5: inactive
  const auto r = solveQp(p);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.termination, kTerminationUnconstrained);
  EXPECT_NEAR(r.x(0), 0.0, 1e-12);  // projection of (1, 2, 3) on the plane sum = 3
  EXPECT_NEAR(r.x(1), 1.0, 1e-12);
  EXPECT_NEAR(r.x(2), 2.0, 1e-12);
}

TEST(QpSolver, AnActiveLimitGoesToTheActiveSetSolver) {
  QpProblem p = problem();
  p.lb = Eigen::Vector3d::Constant(-10.0);
  p.ub = Eigen::Vector3d(10.0, 10.0, 1.5);  // x2 <= 1.5: active
  const auto r = solveQp(p);
  ASSERT_TRUE(r.ok);
  EXPECT_NE(r.termination, kTerminationUnconstrained);
  // x2 = 1.5, and the rest of the plane's projection: x0 + x1 = 1.5 with x1 - x0 = 1.
  EXPECT_NEAR(r.x(2), 1.5, 1e-6);
  EXPECT_NEAR(r.x(0), 0.25, 1e-6);
  EXPECT_NEAR(r.x(1), 1.25, 1e-6);

  QpProblem q = problem();
  q.A_in = Eigen::RowVector3d(0.0, 0.0, 1.0);
  q.b_in = Eigen::VectorXd::Constant(1, 1.5);  // the same limit as an inequality row
  const auto s = solveQp(q);
  ASSERT_TRUE(s.ok);
  EXPECT_NE(s.termination, kTerminationUnconstrained);
  EXPECT_LT((s.x - r.x).norm(), 1e-6);
}

TEST(QpSolver, MalformedProblemsFailWithoutThrowing) {
  QpProblem p = problem();
  p.g = Eigen::Vector2d::Zero();
  EXPECT_FALSE(solveQp(p).ok);
  QpProblem empty;
  EXPECT_FALSE(solveQp(empty).ok);
}

}  // namespace
