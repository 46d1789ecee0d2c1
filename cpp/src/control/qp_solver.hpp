#pragma once
// Private wrapper around ALGLIB's dense QP solver (minqp, BLEIC active set), with an exact
// fast path when no inequality or bound is active:
//   min 0.5 x^T H x + g^T x   s.t.  A_eq x = b_eq,  A_in x <= b_in,  lb <= x <= ub.
// Eigen in, Eigen out; never throws (control loops): failures come back as ok = false.
#include <Eigen/Core>

namespace sylva::control::detail {

struct QpProblem {
  Eigen::MatrixXd H;
  Eigen::VectorXd g;
  Eigen::MatrixXd A_eq;
  Eigen::VectorXd b_eq;
  Eigen::MatrixXd A_in;
  Eigen::VectorXd b_in;
  Eigen::VectorXd lb;  ///< empty = unbounded
  Eigen::VectorXd ub;
};

/// QpResult.termination when no inequality or bound was active: the KKT solution of the
/// equality-constrained problem satisfied them, and ALGLIB was not called.
constexpr int kTerminationUnconstrained = 100;

struct QpResult {
  bool ok = false;
  int termination = 0;  ///< ALGLIB termination type (> 0 success), or kTerminationUnconstrained
  Eigen::VectorXd x;
};

QpResult solveQp(const QpProblem& problem) noexcept;

}  // namespace sylva::control::detail
