// Arm benchmark: the time of one task-priority ArmIk solve (2 QP levels), and a
// sweep of simulated grabs (ArmPlanner + ArmController on sim::SimulatedMachine) over tree
// distances x directions. Prints JSON. Usage: bench_arm [--quick]
// The Python evaluation `sylva eval arm` runs the same sweep through the bindings.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "sylva/control/arm_controller.hpp"
#include "sylva/control/arm_ik.hpp"
#include "sylva/planning/arm_planner.hpp"
#include "sylva/sim/simulated_machine.hpp"

using namespace sylva;

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  const std::vector<double> distances = quick ? std::vector<double>{3.0, 5.5, 8.0} : std::vector<double>{3, 4, 5, 6, 7, 8};
  const std::vector<double> directions =
      quick ? std::vector<double>{0, 90, 180, 270} : std::vector<double>{0, 45, 90, 135, 180, 225, 270, 315};
  // ---- IK solve time ----
  machine::HeapKinematics kin;
  control::ArmIk ik(kin);
  machine::ArmJoints q{0.3, -1.4, 0.5, 0.0};
  control::ArmIkReference ref;
  ref.position = kin.gripperInBase(0.2, q).translation + Eigen::Vector3d(0.3, 0.2, 0.1);
  ref.has_joint_reference = true;
  ref.joint_position << 0.2, 0.3, -1.4, 0.5, 0.0;
  const int reps = 300;
  const auto t0 = std::chrono::steady_clock::now();
  double sink = 0.0;
  for (int i = 0; i < reps; ++i) sink += ik.solve(0.0, q, ref, 0.01).velocity[1];
  const double ik_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / reps;
  std::printf("{\n  \"machine\": \"Debian 12, 2 cores (shared)\",\n  \"ik_solve_us\": %.1f,\n  \"ik_check\": %.3g,\n", ik_us, sink);
  std::printf("  \"trials\": [\n");
  bool first = true;
  int success = 0, total = 0;
  for (double d : distances) {
    for (double a : directions) {
      sim::SimulatedMachineConfig sc;
      sc.terrain_size_m = 40.0;
      sim::SimulatedMachine m(sc);
      m.run(20);
      const machine::MachineState s0 = m.state();
      const machine::ArmJoints q0 = machine::armJoints(s0);
      const double r = a * M_PI / 180.0;
      const auto plan = planning::ArmPlanner(m.kinematics()).plan(s0.cabin_yaw_rad, q0, {d * std::cos(r), d * std::sin(r), 0.0}, 0.2);
      ++total;
      std::printf("%s    {\"distance_m\": %.1f, \"direction_deg\": %.0f, \"plan\": \"%s\"", first ? "" : ",\n", d, a,
                  planning::armPlanStatusName(plan.status));
      first = false;
      if (plan.ok()) {
        control::ArmController c(m.kinematics());
        const auto w0 = std::chrono::steady_clock::now();
        const auto res = c.run(m, plan.trajectory, true, 0.0, false);
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
        const bool ok = res.status == control::ArmTrackingStatus::Reached && res.final_position_error_m <= 0.05 &&
                        res.final_yaw_error_rad <= 3.0 * M_PI / 180.0 && res.max_cylinder_speed_ratio <= 1.0 &&
                        res.max_flow_ratio <= 1.0 && res.limit_cycles == 0;
        success += ok ? 1 : 0;
        std::printf(", \"status\": \"%s\", \"final_position_error_m\": %.5f, \"final_yaw_error_deg\": %.4f, "
                    "\"max_cylinder_speed_ratio\": %.3f, \"max_flow_ratio\": %.3f, \"limit_cycles\": %d, "
                    "\"manoeuvre_time_s\": %.2f, \"planned_duration_s\": %.2f, \"max_tracking_error_m\": %.3f, "
                    "\"wall_time_s\": %.2f, \"success\": %s}",
                    control::armTrackingStatusName(res.status), res.final_position_error_m,
                    res.final_yaw_error_rad * 180.0 / M_PI, res.max_cylinder_speed_ratio, res.max_flow_ratio,
                    res.limit_cycles, res.duration_s, plan.trajectory.duration(), res.max_tracking_error_m, wall,
                    ok ? "true" : "false");
      } else {
        std::printf(", \"success\": false}");
      }
      std::fflush(stdout);
    }
  }
  std::printf("\n  ],\n  \"success\": %d,\n  \"total\": %d\n}\n", success, total);
  return 0;
}
