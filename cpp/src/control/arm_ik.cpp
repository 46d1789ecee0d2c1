#include "sylva/control/arm_ik.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "qp_solver.hpp"
#include "sylva/core/error.hpp"
#include "sylva/core/pose.hpp"

namespace sylva::control {

const char* armIkStatusName(ArmIkStatus status) {
  switch (status) {
    case ArmIkStatus::Ok: return "ok";
    case ArmIkStatus::Limited: return "limited";
    case ArmIkStatus::SolverFailed: return "solver_failed";
  }
  return "unknown";
}

void ArmIkConfig::visitFields(FieldVisitor& v) {
  v.field("position_gain_per_s", position_gain_per_s);
  v.field("yaw_gain_per_s", yaw_gain_per_s);
  v.field("joint_gain_per_s", joint_gain_per_s);
  v.field("yaw_weight_m_per_rad", yaw_weight_m_per_rad);
  v.field("limit_fraction", limit_fraction);
  v.field("position_limit_gain_per_s", position_limit_gain_per_s);
  v.field("position_limit_margin", position_limit_margin);
  v.field("dipper_singularity_margin_rad", dipper_singularity_margin_rad);
  v.field("force_limit_fraction", force_limit_fraction);
  v.field("boom_mass_fraction", boom_mass_fraction);
  v.field("dipper_mass_fraction", dipper_mass_fraction);
  v.field("telescope_mass_fraction", telescope_mass_fraction);
  v.field("gripper_mass_fraction", gripper_mass_fraction);
  v.field("payload_kg", payload_kg);
  v.field("gripper_yaw_rate_max_radps", gripper_yaw_rate_max_radps);
  v.field("regularization", regularization);
}

void ArmIkConfig::validate() const {
  const std::string n = "ArmIkConfig.";
  auto nonneg = [&](double value, const char* field) {
    require(std::isfinite(value) && value >= 0.0, n + field + " must be finite and >= 0 (got " + std::to_string(value) + ")");
  };
  auto positive = [&](double value, const char* field) {
    require(std::isfinite(value) && value > 0.0, n + field + " must be finite and > 0 (got " + std::to_string(value) + ")");
  };
  nonneg(position_gain_per_s, "position_gain_per_s");
  nonneg(yaw_gain_per_s, "yaw_gain_per_s");
  nonneg(joint_gain_per_s, "joint_gain_per_s");
  positive(yaw_weight_m_per_rad, "yaw_weight_m_per_rad");
  require(std::isfinite(limit_fraction) && limit_fraction > 0.0 && limit_fraction <= 1.0,
          n + "limit_fraction must be in (0, 1]");
  positive(position_limit_gain_per_s, "position_limit_gain_per_s");
  nonneg(position_limit_margin, "position_limit_margin");
  require(std::isfinite(dipper_singularity_margin_rad) && dipper_singularity_margin_rad >= 0.0 &&
              dipper_singularity_margin_rad < 1.0,
          n + "dipper_singularity_margin_rad must be in [0, 1)");
  require(std::isfinite(force_limit_fraction) && force_limit_fraction > 0.0 && force_limit_fraction <= 1.0,
          n + "force_limit_fraction must be in (0, 1]");
  nonneg(boom_mass_fraction, "boom_mass_fraction");
  nonneg(dipper_mass_fraction, "dipper_mass_fraction");
  nonneg(telescope_mass_fraction, "telescope_mass_fraction");
  nonneg(gripper_mass_fraction, "gripper_mass_fraction");
  nonneg(payload_kg, "payload_kg");
  positive(gripper_yaw_rate_max_radps, "gripper_yaw_rate_max_radps");
  positive(regularization, "regularization");
}

ArmIk::ArmIk(const machine::HeapKinematics& kinematics, const ArmIkConfig& config) : kin_(kinematics), config_(config) {
  config_.validate();
}

Eigen::Vector3d ArmIk::staticCylinderForces(const machine::ArmJoints& q) const {
  const auto& k = kin_.config();
  const auto& c = config_;
  constexpr double g = 9.81;
  const double a1 = q.boom_rad;
  const double a12 = q.boom_rad + q.dipper_rad;
  const double lb = k.boom_length_m;
  const double ld = k.dipper_length_m;
  const double t = q.telescope_m;
  // Horizontal lever arms (cabin plane) of the masses from the boom pivot and the elbow.
  const double elbow_r = lb * std::cos(a1);
  const double m_boom = c.boom_mass_fraction * k.arm_mass_kg;
  const double m_dip = c.dipper_mass_fraction * k.arm_mass_kg;
  const double m_tel = c.telescope_mass_fraction * k.arm_mass_kg;
  const double m_tip = c.gripper_mass_fraction * k.arm_mass_kg + c.payload_kg;
  const double dip_r = 0.5 * ld * std::cos(a12);
  const double tel_r = (0.75 * ld + t) * std::cos(a12);
  const double tip_r = (ld + t) * std::cos(a12);
  // Quasi-static equations of motion: actuator torques balance gravity (tau = G(q)).
  const double tau_dipper = g * (m_dip * dip_r + m_tel * tel_r + m_tip * tip_r);
  const double tau_boom = g * (m_boom * 0.5 * elbow_r + (m_dip + m_tel + m_tip) * elbow_r) + tau_dipper;
  const double f_tel = g * (m_tel + m_tip) * std::sin(a12);
  return {tau_boom / k.boom_cylinder.lengthRate(q.boom_rad), tau_dipper / k.dipper_cylinder.lengthRate(q.dipper_rad),
          f_tel};
}

Eigen::Matrix<double, 3, 5> ArmIk::positionJacobian(double cabin_yaw_rad, const machine::ArmJoints& q) const {
  const Eigen::Vector3d p_cabin = kin_.gripperInCabin(q);
  const double cy = std::cos(cabin_yaw_rad);
  const double sy = std::sin(cabin_yaw_rad);
  const Eigen::Vector3d p(cy * p_cabin.x(), sy * p_cabin.x(), p_cabin.z());
  const Eigen::Matrix<double, 2, 3> ja = kin_.armJacobian(q);
  Eigen::Matrix<double, 3, 5> j = Eigen::Matrix<double, 3, 5>::Zero();
  j.col(0) << -p.y(), p.x(), 0.0;  // cabin yaw: e_z x p
  for (int i = 0; i < 3; ++i) j.col(1 + i) << cy * ja(0, i), sy * ja(0, i), ja(1, i);
  return j;
}

namespace {

// Constraint rows G x <= h over the joint velocities x (cabin, boom, dipper, telescope,
// gripper yaw).
using Row = Eigen::Matrix<double, 1, 5>;
struct Constraints {
  std::vector<Row> rows;
  std::vector<double> rhs;
  void add(const Row& g, double h) {
    rows.push_back(g);
    rhs.push_back(h);
  }
  void upper(int i, double h) {  // x_i <= h
    Row g = Row::Zero();
    g(i) = 1.0;
    add(g, h);
  }
  void lower(int i, double l) {  // x_i >= l
    Row g = Row::Zero();
    g(i) = -1.0;
    add(g, -l);
  }
};

}  // namespace

ArmIkOutput ArmIk::solve(double cabin_yaw_rad, const machine::ArmJoints& q, const ArmIkReference& ref,
                         double dt_s) const noexcept {
  ArmIkOutput out;
  try {
    if (!(dt_s > 0.0) || !std::isfinite(cabin_yaw_rad) || !ref.position.allFinite() || !ref.velocity.allFinite() ||
        !std::isfinite(ref.yaw_rad) || !std::isfinite(ref.yaw_rate_radps) || !ref.joint_position.allFinite() ||
        !ref.joint_velocity.allFinite())
      return out;
    const auto& k = kin_.config();
    const auto& c = config_;
    const machine::CylinderConfig* cyl[3] = {&k.boom_cylinder, &k.dipper_cylinder, &k.telescope_cylinder};
    const double qa[3] = {q.boom_rad, q.dipper_rad, q.telescope_m};
    const double lo[3] = {k.boom_min_rad, k.dipper_min_rad, 0.0};
    const double hi[3] = {k.boom_max_rad, std::min(k.dipper_max_rad, -c.dipper_singularity_margin_rad), k.telescope_max_m};
    const double f = c.limit_fraction;
    const double kp = c.position_limit_gain_per_s;
    const double margin = c.position_limit_margin;

    Constraints con;
    // ---- levels 1 and 3: cylinder forces from the quasi-static model, linearised one cycle ahead ----
    const Eigen::Vector3d force = staticCylinderForces(q);
    Eigen::Matrix3d dforce;
    for (int j = 0; j < 3; ++j) {
      machine::ArmJoints qp = q, qm = q;
      double* pp[3] = {&qp.boom_rad, &qp.dipper_rad, &qp.telescope_m};
      double* pm[3] = {&qm.boom_rad, &qm.dipper_rad, &qm.telescope_m};
      *pp[j] += 1e-5;
      *pm[j] -= 1e-5;
      dforce.col(j) = (staticCylinderForces(qp) - staticCylinderForces(qm)) / 2e-5;
    }
    for (int i = 0; i < 3; ++i) {
      const double push = c.force_limit_fraction * cyl[i]->maxForce(true);
      const double pull = c.force_limit_fraction * cyl[i]->maxForce(false);
      Row g = Row::Zero();
      g.segment<3>(1) = dforce.row(i) * dt_s;
      // F + dF <= push and F + dF >= -pull; already beyond: only motions that relieve it.
      con.add(g, std::max(0.0, push - force[i]));
      con.add(-g, std::max(0.0, pull + force[i]));
    }
    // ---- level 3: cylinder velocity and position (stroke) limits, joint ranges ----
    for (int i = 0; i < 3; ++i) {
      const double rate = cyl[i]->lengthRate(qa[i]);
      const double vmax = f * cyl[i]->max_speed_mps / std::abs(rate);
      con.upper(1 + i, vmax);
      con.lower(1 + i, -vmax);
      const double len = cyl[i]->length(qa[i]);
      Row g = Row::Zero();
      g(1 + i) = rate;  // rod speed
      con.add(g, std::max(0.0, kp * (cyl[i]->stroke_max_m - margin - len)));
      con.add(-g, std::max(0.0, kp * (len - cyl[i]->stroke_min_m - margin)));
      con.upper(1 + i, std::max(0.0, kp * (hi[i] - margin - qa[i])));
      con.lower(1 + i, std::min(0.0, kp * (lo[i] + margin - qa[i])));
    }
    con.upper(0, f * k.cabin_yaw_rate_radps);
    con.lower(0, -f * k.cabin_yaw_rate_radps);
    con.upper(4, std::min(c.gripper_yaw_rate_max_radps, std::max(0.0, kp * (k.gripper_yaw_limit_rad - margin - q.gripper_yaw_rad))));
    con.lower(4, std::max(-c.gripper_yaw_rate_max_radps, std::min(0.0, kp * (-k.gripper_yaw_limit_rad + margin - q.gripper_yaw_rad))));
    // ---- level 2: pump flow, sum_i max(A_p s_i, -A_a s_i) <= Q (s_i rod speed) ----
    // A sum of maxima is below Q exactly when every choice of one term per cylinder is: 2^3
    // rows (instead of three auxiliary variables, whose lower bounds are active in every
    // cycle and kept each QP away from the solver's exact unconstrained path).
    for (int pattern = 0; pattern < 8; ++pattern) {
      Row g = Row::Zero();
      for (int i = 0; i < 3; ++i) {
        const double rate = cyl[i]->lengthRate(qa[i]);
        g(1 + i) = (pattern >> i & 1) ? -cyl[i]->annulusAreaM2() * rate : cyl[i]->pistonAreaM2() * rate;
      }
      con.add(g, f * k.pump_flow_max_m3ps);
    }
    const auto m = static_cast<Eigen::Index>(con.rows.size());
    Eigen::MatrixXd G(m, 5);
    Eigen::VectorXd h(m);
    for (Eigen::Index r = 0; r < m; ++r) {
      G.row(r) = con.rows[static_cast<std::size_t>(r)];
      h(r) = con.rhs[static_cast<std::size_t>(r)];
    }

    // ---- level 4: end-effector position and yaw ----
    const Eigen::Vector3d p = kin_.gripperInBase(cabin_yaw_rad, q).translation;
    const double yaw_g = cabin_yaw_rad + q.gripper_yaw_rad;
    Eigen::Matrix<double, 4, 5> a4 = Eigen::Matrix<double, 4, 5>::Zero();
    a4.topRows<3>() = positionJacobian(cabin_yaw_rad, q);
    a4(3, 0) = c.yaw_weight_m_per_rad;
    a4(3, 4) = c.yaw_weight_m_per_rad;
    Eigen::Vector4d b4;
    b4.head<3>() = ref.velocity + c.position_gain_per_s * (ref.position - p);
    b4(3) = c.yaw_weight_m_per_rad * (ref.yaw_rate_radps + c.yaw_gain_per_s * wrapAngle(ref.yaw_rad - yaw_g));
    // ---- level 5: planned joints (redundancy resolution) ----
    Eigen::Matrix<double, 5, 5> a5 = Eigen::Matrix<double, 5, 5>::Identity();
    Eigen::Matrix<double, 5, 1> b5 = Eigen::Matrix<double, 5, 1>::Zero();
    if (ref.has_joint_reference) {
      Eigen::Matrix<double, 5, 1> e;
      e << wrapAngle(ref.joint_position[0] - cabin_yaw_rad), ref.joint_position[1] - q.boom_rad,
          ref.joint_position[2] - q.dipper_rad, ref.joint_position[3] - q.telescope_m,
          ref.joint_position[4] - q.gripper_yaw_rad;
      b5 = ref.joint_velocity + c.joint_gain_per_s * e;
    }

    // ---- the stack: y = y0 + Z w, each level in the null space of the ones above ----
    Eigen::VectorXd y0 = Eigen::VectorXd::Zero(5);
    Eigen::MatrixXd Z = Eigen::MatrixXd::Identity(5, 5);
    auto level = [&](const Eigen::MatrixXd& a, const Eigen::VectorXd& b) -> bool {
      const Eigen::MatrixXd az = a * Z;
      const Eigen::VectorXd r = b - a * y0;
      detail::QpProblem qp;
      qp.H = az.transpose() * az + c.regularization * Eigen::MatrixXd::Identity(Z.cols(), Z.cols());
      qp.g = -az.transpose() * r;
      const Eigen::MatrixXd gz = G * Z;
      const Eigen::VectorXd hz = h - G * y0;
      std::vector<Eigen::Index> keep;
      for (Eigen::Index i = 0; i < gz.rows(); ++i)
        if (gz.row(i).norm() > 1e-12) keep.push_back(i);
      qp.A_in.resize(static_cast<Eigen::Index>(keep.size()), Z.cols());
      qp.b_in.resize(static_cast<Eigen::Index>(keep.size()));
      for (std::size_t i = 0; i < keep.size(); ++i) {
        qp.A_in.row(static_cast<Eigen::Index>(i)) = gz.row(keep[i]);
        qp.b_in(static_cast<Eigen::Index>(i)) = std::max(hz(keep[i]), 0.0);  // y0 is feasible up to round-off
      }
      const detail::QpResult res = detail::solveQp(qp);
      if (!res.ok) return false;
      y0 += Z * res.x;
      // Null space of this level's task within the current one.
      Eigen::JacobiSVD<Eigen::MatrixXd> svd(az, Eigen::ComputeFullV);
      const Eigen::VectorXd& sv = svd.singularValues();
      const double tol = 1e-6 * std::max(1.0, sv.size() > 0 ? sv(0) : 0.0);
      Eigen::Index rank = 0;
      for (Eigen::Index i = 0; i < sv.size(); ++i)
        if (sv(i) > tol) ++rank;
      Z = Z * svd.matrixV().rightCols(Z.cols() - rank);
      return true;
    };
    if (!level(a4, b4)) return out;
    const Eigen::VectorXd x4 = y0.head<5>();
    if (Z.cols() > 0 && !level(a5, b5)) return out;

    out.velocity = y0.head<5>();
    out.task_residual = (a4 * out.velocity - b4).norm();
    const double residual_at_level4 = (a4 * x4 - b4).norm();
    out.status = residual_at_level4 > 1e-4 + 1e-3 * b4.norm() ? ArmIkStatus::Limited : ArmIkStatus::Ok;
    const Eigen::Vector3d qd = out.velocity.segment<3>(1);
    out.flow_m3ps = kin_.armFlow(q, qd);
    for (int i = 0; i < 3; ++i) out.cylinder_speed_mps[i] = cyl[i]->lengthRate(qa[i]) * qd[i];
    out.cylinder_force_n = force;
  } catch (...) {
    out = ArmIkOutput{};
  }
  return out;
}

}  // namespace sylva::control
