#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "sylva/control/chassis_balancer.hpp"
#include "sylva/core/error.hpp"

using namespace sylva;
using namespace sylva::control;
using namespace sylva::machine;

namespace {
std::array<Eigen::Vector3d, kLegCount> neutralContacts(const HeapKinematics& k) {
  std::array<Eigen::Vector3d, kLegCount> c;
  for (int i = 0; i < kLegCount; ++i) {
    const Leg leg = static_cast<Leg>(i);
    c[static_cast<std::size_t>(i)] = k.contactPoint(leg, k.neutralFlexion(leg));
  }
  return c;
}
}  // namespace

TEST(ChassisBalancer, DistributesTheWeight) {
  HeapKinematics k;
  ChassisBalancer b(k);
  Eigen::Matrix<double, 6, 1> w = Eigen::Matrix<double, 6, 1>::Zero();
  w(2) = k.config().totalMassKg() * 9.81;
  const auto out = b.distribute(w, neutralContacts(k));
  ASSERT_TRUE(out.solver_ok);
  double fz = 0.0;
  for (const auto& f : out.contact_forces_n) {
    fz += f.z();
    EXPECT_GE(f.z(), b.config().min_contact_force_n - 1.0);
  }
  EXPECT_NEAR(fz, w(2), 1e-3 * w(2));
  EXPECT_LT((out.wrench_achieved - w).norm(), 1e-3 * w(2));
}

TEST(ChassisBalancer, RespectsUnilateralAndFrictionConstraints) {
  HeapKinematics k;
  ChassisBalancerConfig cfg;
  cfg.min_contact_force_n = 8000.0;
  ChassisBalancer b(k, cfg);
  Eigen::Matrix<double, 6, 1> w = Eigen::Matrix<double, 6, 1>::Zero();
  w(2) = 1.2e5;
  w(1) = 4.0e4;   // lateral force (holding on a side slope)
  w(3) = 3.0e5;   // more roll torque than the contacts can give with f_z >= f_min
  const auto out = b.distribute(w, neutralContacts(k));
  ASSERT_TRUE(out.solver_ok);
  const double mu = cfg.friction_coefficient / std::sqrt(2.0);
  for (const auto& f : out.contact_forces_n) {
    EXPECT_GE(f.z(), cfg.min_contact_force_n - 1.0);
    EXPECT_LE(std::abs(f.x()), mu * f.z() + 1.0);
    EXPECT_LE(std::abs(f.y()), mu * f.z() + 1.0);
  }
  // The left wheels (y > 0) carry more than the right ones to make the + roll torque.
  EXPECT_GT(out.contact_forces_n[0].z(), out.contact_forces_n[1].z());
  EXPECT_GT(out.wrench_achieved(3), 0.5 * 1.2e5 * 0.9);
  EXPECT_LT(out.wrench_achieved(3), w(3));  // saturated by the constraints
}

TEST(ChassisBalancer, UpdateCommandsForcesThatLevelTheChassis) {
  HeapKinematics k;
  ChassisBalancer b(k);
  MachineState s;
  for (int i = 0; i < kLegCount; ++i) s.legs[static_cast<std::size_t>(i)].flexion_rad = k.neutralFlexion(static_cast<Leg>(i));
  s.imu.roll_rad = 0.1;  // left side up: more load on the right legs brings it down
  const auto out = b.update(s, 0.01);
  ASSERT_TRUE(out.solver_ok);
  EXPECT_GT(out.contact_forces_n[1].z(), out.contact_forces_n[0].z());
  MachineCommand c;
  ChassisBalancer::apply(out, c);
  EXPECT_FALSE(c.hold_legs);
  // Front legs (wheel ahead of the hip) need positive torque to carry load, rear legs negative.
  EXPECT_GT(c.flexion_force_n[0], 0.0);
  EXPECT_LT(c.flexion_force_n[2], 0.0);
  ChassisBalancerConfig bad;
  bad.friction_coefficient = 0.0;
  EXPECT_THROW(ChassisBalancer(k, bad), InvalidArgument);
}

// The contact-aware leg law (load_feedback_gain): an unloaded wheel is pushed down harder
// than its share, an overloaded one is lifted, and without a load estimate (NaN) or with
// gain 0 the leg tracks its share open loop.
TEST(ChassisBalancer, LoadFeedbackPushesUnloadedLegsAndLiftsOverloadedOnes) {
  HeapKinematics k;
  MachineState s;
  for (int i = 0; i < kLegCount; ++i) s.legs[static_cast<std::size_t>(i)].flexion_rad = k.neutralFlexion(static_cast<Leg>(i));
  auto command = [&](double gain, std::array<double, kLegCount> loads) {
    ChassisBalancerConfig cfg;
    cfg.load_feedback_gain = gain;
    ChassisBalancer b(k, cfg);
    for (int i = 0; i < kLegCount; ++i) s.legs[static_cast<std::size_t>(i)].contact_force_n = loads[static_cast<std::size_t>(i)];
    return b.update(s, 0.01);
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const BalanceOutput open = command(0.0, {0.0, 0.0, 0.0, 0.0});
  const double share = open.contact_forces_n[0].z();
  ASSERT_GT(share, 1.0e4);
  // Every wheel carries exactly its share: the feedback adds nothing.
  std::array<double, kLegCount> shares{};
  for (int i = 0; i < kLegCount; ++i) shares[static_cast<std::size_t>(i)] = open.contact_forces_n[static_cast<std::size_t>(i)].z();
  const BalanceOutput even = command(3.0, shares);
  for (int i = 0; i < kLegCount; ++i)
    EXPECT_NEAR(even.flexion_force_n[static_cast<std::size_t>(i)], open.flexion_force_n[static_cast<std::size_t>(i)], 1.0);
  // LF in the air, LR pressed with three times its share.
  const BalanceOutput fb = command(3.0, {0.0, shares[1], 3.0 * shares[2], shares[3]});
  EXPECT_NEAR(fb.flexion_force_n[0], 4.0 * open.flexion_force_n[0], 1.0);  // (1 + gain) x share: extends at once
  EXPECT_GT(fb.flexion_force_n[2], 0.0);  // rear leg: positive torque lifts its wheel (the leg yields)
  // No estimate: open loop.
  const BalanceOutput no_estimate = command(3.0, {nan, nan, nan, nan});
  for (int i = 0; i < kLegCount; ++i)
    EXPECT_NEAR(no_estimate.flexion_force_n[static_cast<std::size_t>(i)], open.flexion_force_n[static_cast<std::size_t>(i)], 1.0);
  ChassisBalancerConfig bad;
  bad.load_filter_time_s = -0.1;
  EXPECT_THROW(ChassisBalancer(k, bad), InvalidArgument);
}

TEST(BalanceMonitor, RmsPeaksAndContactLoss) {
  HeapKinematics k;
  BalanceMonitor mon(k, 1000.0);
  MachineState s;
  for (int i = 0; i < kLegCount; ++i) {
    auto& l = s.legs[static_cast<std::size_t>(i)];
    l.flexion_rad = k.neutralFlexion(static_cast<Leg>(i));
    l.contact_force_n = 3.0e4;
  }
  // 100 cycles of 10 ms: roll alternates +-0.02 rad, pitch 0.01; the right rear wheel is
  // off the ground for 25 cycles, back on, then off again for 10.
  for (int c = 0; c < 100; ++c) {
    s.imu.roll_rad = (c % 2 == 0) ? 0.02 : -0.02;
    s.imu.pitch_rad = 0.01;
    s.legs[3].contact_force_n = (c >= 10 && c < 35) || (c >= 60 && c < 70) ? 0.0 : 3.0e4;
    mon.add(s, 0.01);
  }
  const BalanceStats st = mon.stats();
  EXPECT_EQ(st.samples, 100);
  EXPECT_NEAR(st.duration_s, 1.0, 1e-9);
  EXPECT_NEAR(st.roll_rms_rad, 0.02, 1e-12);
  EXPECT_NEAR(st.pitch_rms_rad, 0.01, 1e-12);
  EXPECT_NEAR(st.roll_max_abs_rad, 0.02, 1e-12);
  EXPECT_NEAR(st.longest_contact_loss_s[3], 0.25, 1e-9);
  EXPECT_NEAR(st.longest_contact_loss_max_s, 0.25, 1e-9);
  EXPECT_EQ(st.longest_contact_loss_s[0], 0.0);
  EXPECT_EQ(st.min_contact_force_n[3], 0.0);
  EXPECT_EQ(st.max_contact_force_n[0], 3.0e4);
  EXPECT_NEAR(st.height_min_m, st.height_max_m, 1e-12);
  EXPECT_EQ(st.flexion_stop_cycles, 0);
  // A balancer output at the force limit counts as saturated.
  BalanceOutput out;
  out.solver_ok = true;
  out.flexion_force_n = {k.config().flexion_max_force_n, 0.0, 0.0, 0.0};
  mon.add(s, 0.01, &out);
  EXPECT_EQ(mon.stats().force_saturated_cycles, 1);
  mon.reset();
  EXPECT_EQ(mon.stats().samples, 0);
  EXPECT_THROW(BalanceMonitor(k, -1.0), InvalidArgument);
}
