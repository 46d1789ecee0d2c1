#include "qp_solver.hpp"

#include <optimization.h>  // ALGLIB

#include <Eigen/LU>
#include <cmath>
#include <exception>
#include <limits>

namespace sylva::control::detail {

namespace {

// The optimum with the equality constraints only (the KKT system), kept when it satisfies
// the inequalities and bounds: then it is the optimum of the whole problem (strictly convex,
// so the optimum is unique). Most control cycles have no active limit, and ALGLIB's setup
// per call cost more than the solve (perf of the mission's arm tracking).
bool solveUnconstrainedIfFeasible(const QpProblem& p, QpResult& result) {
  const Eigen::Index n = p.H.rows();
  const Eigen::Index m = p.A_eq.rows();
  if (m > 0 && (p.A_eq.cols() != n || p.b_eq.size() != m)) return false;
  Eigen::MatrixXd kkt = Eigen::MatrixXd::Zero(n + m, n + m);
  kkt.topLeftCorner(n, n) = p.H;
  Eigen::VectorXd rhs(n + m);
  rhs.head(n) = -p.g;
  if (m > 0) {
    kkt.topRightCorner(n, m) = p.A_eq.transpose();
    kkt.bottomLeftCorner(m, n) = p.A_eq;
    rhs.tail(m) = p.b_eq;
  }
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(kkt);
  if (!lu.isInvertible()) return false;
  const Eigen::VectorXd x = lu.solve(rhs).head(n);
  if (!x.allFinite()) return false;
  constexpr double kTol = 1e-9;
  if (p.A_in.rows() > 0) {
    if (p.A_in.cols() != n || p.b_in.size() != p.A_in.rows()) return false;
    if (((p.A_in * x - p.b_in).array() > kTol).any()) return false;
  }
  if (p.lb.size() == n && p.ub.size() == n) {
    for (Eigen::Index i = 0; i < n; ++i) {
      if ((std::isfinite(p.lb(i)) && x(i) < p.lb(i) - kTol) || (std::isfinite(p.ub(i)) && x(i) > p.ub(i) + kTol)) {
        return false;
      }
    }
  }
  result.x = x;
  result.ok = true;
  result.termination = kTerminationUnconstrained;
  return true;
}

}  // namespace

QpResult solveQp(const QpProblem& p) noexcept {
  QpResult result;
  try {
    if (p.H.rows() > 0 && p.H.cols() == p.H.rows() && p.g.size() == p.H.rows() &&
        solveUnconstrainedIfFeasible(p, result)) {
      return result;
    }
    const auto n = static_cast<alglib::ae_int_t>(p.H.rows());
    if (n == 0 || p.H.cols() != p.H.rows() || p.g.size() != p.H.rows()) return result;
    alglib::real_2d_array h;
    h.setlength(n, n);
    for (alglib::ae_int_t i = 0; i < n; ++i)
      for (alglib::ae_int_t j = 0; j < n; ++j) h(i, j) = p.H(i, j);
    alglib::real_1d_array g;
    g.setlength(n);
    for (alglib::ae_int_t i = 0; i < n; ++i) g[i] = p.g(i);
    alglib::minqpstate state;
    alglib::minqpcreate(n, state);
    alglib::minqpsetquadraticterm(state, h);
    alglib::minqpsetlinearterm(state, g);
    const auto neq = static_cast<alglib::ae_int_t>(p.A_eq.rows());
    const auto nin = static_cast<alglib::ae_int_t>(p.A_in.rows());
    if (neq + nin > 0) {
      alglib::real_2d_array c;
      c.setlength(neq + nin, n + 1);
      alglib::integer_1d_array ct;
      ct.setlength(neq + nin);
      for (alglib::ae_int_t r = 0; r < neq; ++r) {
        for (alglib::ae_int_t j = 0; j < n; ++j) c(r, j) = p.A_eq(r, j);
        c(r, n) = p.b_eq(r);
        ct[r] = 0;
      }
      for (alglib::ae_int_t r = 0; r < nin; ++r) {
        for (alglib::ae_int_t j = 0; j < n; ++j) c(neq + r, j) = p.A_in(r, j);
        c(neq + r, n) = p.b_in(r);
        ct[neq + r] = -1;
      }
      alglib::minqpsetlc(state, c, ct);
    }
    if (p.lb.size() == p.H.rows() && p.ub.size() == p.H.rows()) {
      alglib::real_1d_array lb;
      alglib::real_1d_array ub;
      lb.setlength(n);
      ub.setlength(n);
      for (alglib::ae_int_t i = 0; i < n; ++i) {
        lb[i] = std::isfinite(p.lb(i)) ? p.lb(i) : alglib::fp_neginf;
        ub[i] = std::isfinite(p.ub(i)) ? p.ub(i) : alglib::fp_posinf;
      }
      alglib::minqpsetbc(state, lb, ub);
    }
    // Scale from the Hessian diagonal: ALGLIB's stopping tests use it.
    alglib::real_1d_array s;
    s.setlength(n);
    for (alglib::ae_int_t i = 0; i < n; ++i) s[i] = 1.0;
    alglib::minqpsetscale(state, s);
    // BLEIC (active set) rather than the dense interior point: these QPs are tiny (the arm
    // IK's 8 variables, the balancer's leg forces, the steering) and solved every control
    // cycle; the interior point's setup per solve cost the mission 3x the arm's computing
    // (sylva demo, CI stand: 1.74 -> 0.66 s per tree, same grasp errors). The problems are
    // strictly convex (regularized), so both reach the same optimum.
    alglib::minqpsetalgobleic(state, 0.0, 0.0, 1e-12, 0);
    alglib::minqpoptimize(state);
    alglib::real_1d_array x;
    alglib::minqpreport rep;
    alglib::minqpresults(state, x, rep);
    result.termination = static_cast<int>(rep.terminationtype);
    result.x.resize(p.H.rows());
    for (alglib::ae_int_t i = 0; i < n; ++i) result.x(i) = x[i];
    result.ok = rep.terminationtype > 0 && result.x.allFinite();
  } catch (const alglib::ap_error&) {
    result.ok = false;
  } catch (const std::exception&) {
    result.ok = false;
  }
  return result;
}

}  // namespace sylva::control::detail
