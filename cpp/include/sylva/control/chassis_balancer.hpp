#pragma once
// Chassis balancing (the paper's hip balancing controller, Sec. 7.1, after Hutter et al.
// 2016): virtual model control computes the net force and torque on the chassis that bring
// roll, pitch and height to their references,
//   F = -m g_base + e_z [k_h (h_d - h) - d_h hdot],
//   tau_x = k_r e_phi + k_i int(e_phi) - d_r omega_x,   tau_y = k_p e_theta + k_i int(e_theta) - d_p omega_y,
// and distributes it to the four wheel contacts as a QP over the 3D contact forces f_i
// (ALGLIB minqp):
//   min || A f - w ||^2_S + alpha ||f||^2   s.t.  f_z,i >= f_min,  |f_x,i|, |f_y,i| <= mu f_z,i
// (unilateral contacts with a linearised friction cone). Each leg tracks its share through
// the flexion cylinder force tau_i = (r_x f_z - r_z f_x)_i / lever. Proprioceptive only: roll,
// pitch and rates from the chassis IMU, height and contact positions from the leg joints.
#include <array>

#include "sylva/core/config.hpp"
#include "sylva/machine/heap_kinematics.hpp"
#include "sylva/machine/machine.hpp"

namespace sylva::control {

/// Parameters of the chassis balancer (paper Sec. 7.1): a PD law on roll, pitch and
/// height gives a desired wrench, distributed to the four wheels by a QP.
struct ChassisBalancerConfig {
  double roll_ref_rad = 0.0;     ///< keep the chassis level (paper Sec. 7.1)
  double pitch_ref_rad = 0.0;    ///< keep the chassis level (paper Sec. 7.1)
  double height_ref_m = 1.65;    ///< hip height above the contacts (HEAP neutral stance)
  double roll_stiffness_nm_per_rad = 6.0e5;   ///< P gain on the roll error
  double roll_damping_nms_per_rad = 1.5e5;    ///< D gain on the roll rate
  double pitch_stiffness_nm_per_rad = 1.2e6;  ///< P gain on the pitch error (the longer axis carries more)
  double pitch_damping_nms_per_rad = 3.0e5;   ///< D gain on the pitch rate
  double attitude_integral_gain = 3.0e5;  ///< N m / (rad s): removes the steady roll/pitch error on slopes
  double height_stiffness_n_per_m = 3.0e5;    ///< P gain on the height error
  double height_damping_ns_per_m = 8.0e4;     ///< D gain on the height rate
  double friction_coefficient = 0.5;  ///< friction cone used in the distribution (conservative)
  double min_contact_force_n = 5000.0;  ///< keep every wheel loaded (traction, no lift-off)
  double regularization = 1e-4;       ///< alpha: prefers even loads
  double com_x_m = -0.1;             ///< centre of mass in the base frame, x
  double com_z_m = 1.5;              ///< centre of mass in the base frame, z
  /// Contact-aware leg law: each stance leg's force command gets feedback on its measured
  /// wheel load (MachineState::legs[i].contact_force_n, from the flexion cylinder pressures
  /// on the machine), low-pass filtered against the contact's bouncing:
  ///   tau_i += dx_i * load_feedback_gain * (f_z,i(QP) - F_z,i(measured)).
  /// A wheel that loses its load (the diagonal lifted while the other front wheel climbs a
  /// stump, a wheel rolling off it) is pushed down with up to (1 + gain) times its share, so
  /// its leg extends at once instead of at the few cm/s the 5 kN minimum-load torque gives
  /// against the cylinder damping; an overloaded wheel (pressed against a stump edge) is
  /// lifted, so its leg yields instead of levering the chassis up. 0 = open-loop force
  /// tracking (which leaves a wheel 1.0 s without contact over the 0.4 m stump of
  /// `sylva eval balance`).
  double load_feedback_gain = 3.0;
  double load_filter_time_s = 0.07;  ///< low-pass time constant of the measured wheel loads
  /// Contact state from the legs' load estimate (MachineState::legs[i].contact_force_n,
  /// from the flexion cylinder pressures on the machine): below this a wheel is in the air,
  /// gets no share of the wrench and its leg is swung back towards its neutral flexion.
  /// 0 = off (default): over the 0.4 m stump in the simulator the swing law fought the
  /// wheel landing (roll 4.6 deg RMS with it at 1000 N vs 0.6 deg without; docs/control.md).
  double contact_threshold_n = 0.0;
  double swing_stiffness_nm_per_rad = 1.0e5;  ///< PD of a swinging leg towards neutral flexion, P
  double swing_damping_nms_per_rad = 2.0e4;   ///< PD of a swinging leg, D
  /// Legs keep at least this angle from vertical on their neutral side: at the vertical leg
  /// the flexion torque carries no vertical load and beyond it the torque-load map flips
  /// sign (a leg pushed over would push the chassis the wrong way). A stiff joint-space
  /// spring enforces it.
  double branch_margin_rad = 0.2;
  double branch_stiffness_nm_per_rad = 4.0e5;  ///< stiffness of that spring

  /// Lists every field for YAML loading and dumping (sylva::FieldVisitor).
  void visitFields(FieldVisitor& v);
  /// Throws InvalidArgument naming the first field that is out of range.
  void validate() const;
};

/// One balancing step: the wheel forces and the flexion commands that produce them.
struct BalanceOutput {
  std::array<Eigen::Vector3d, machine::kLegCount> contact_forces_n;  ///< base frame, on the machine
  std::array<double, machine::kLegCount> flexion_force_n{};          ///< cylinder force commands
  /// The wrench the PD law asks for: force (N) and torque (N m) about the centre of mass, base frame.
  Eigen::Matrix<double, 6, 1> wrench_desired = Eigen::Matrix<double, 6, 1>::Zero();
  /// The wrench of the distributed contact forces (same layout).
  Eigen::Matrix<double, 6, 1> wrench_achieved = Eigen::Matrix<double, 6, 1>::Zero();
  double height_m = 0.0;   ///< measured mean hip height above the contacts
  bool solver_ok = false;  ///< false: the QP failed and a fallback distribution was used
  std::array<bool, machine::kLegCount> stance{true, true, true, true};  ///< wheel on the ground
};

/// Levels the chassis with the leg flexion forces while standing or driving. Keeps the
/// integrators between steps; not thread-safe.
class ChassisBalancer {
 public:
  /// A balancer of the machine `kinematics` describes; InvalidArgument for a bad config.
  explicit ChassisBalancer(const machine::HeapKinematics& kinematics,
                           const ChassisBalancerConfig& config = ChassisBalancerConfig{});
  /// One control step of `dt_s` (s) from the machine state (IMU + leg joints). Never throws.
  BalanceOutput update(const machine::MachineState& state, double dt_s) noexcept;
  /// Distributes a desired wrench (force N, torque N m; base frame, about the CoM) to
  /// contacts at `contacts` (base frame, m). Exposed for tests and other callers.
  BalanceOutput distribute(const Eigen::Matrix<double, 6, 1>& wrench,
                           const std::array<Eigen::Vector3d, machine::kLegCount>& contacts) const noexcept;
  /// Writes the flexion forces into a command (hold_legs = false).
  static void apply(const BalanceOutput& out, machine::MachineCommand& command);
  /// The parameters.
  const ChassisBalancerConfig& config() const { return config_; }
  /// Forgets the integrators and the height rate (before a new run).
  void reset();

 private:
  machine::HeapKinematics kin_;  // a copy: small, and the caller need not keep theirs alive
  ChassisBalancerConfig config_;
  BalanceOutput distributeStance(const Eigen::Matrix<double, 6, 1>& wrench,
                                 const std::array<Eigen::Vector3d, machine::kLegCount>& contacts,
                                 const std::array<bool, machine::kLegCount>& stance) const noexcept;
  double last_height_ = -1.0;
  std::array<double, machine::kLegCount> last_flexion_{};
  bool have_last_flexion_ = false;
  std::array<double, machine::kLegCount> load_filtered_{};  // measured wheel loads, low-passed
  bool have_load_ = false;
  double roll_integral_ = 0.0;
  double pitch_integral_ = 0.0;
};

/// Figures of a balancing run: the balancing targets (roll and pitch within 2 deg RMS, no
/// wheel off the ground for more than 0.2 s) and what limits the balancer (flexion force
/// saturation, flexion joints at their stops, legs near vertical where the flexion torque
/// carries no vertical load).
struct BalanceStats {
  int samples = 0;                 ///< control cycles accumulated
  double duration_s = 0.0;         ///< machine time accumulated
  double roll_rms_rad = 0.0;       ///< RMS chassis roll (IMU)
  double pitch_rms_rad = 0.0;      ///< RMS chassis pitch (IMU)
  double roll_max_abs_rad = 0.0;   ///< largest |roll|
  double pitch_max_abs_rad = 0.0;  ///< largest |pitch|
  double height_min_m = 0.0;  ///< mean hip height above the contacts (leg kinematics), lowest
  double height_max_m = 0.0;  ///< mean hip height above the contacts, highest
  /// Smallest / largest measured vertical wheel load per leg (LF, RF, LR, RR).
  std::array<double, machine::kLegCount> min_contact_force_n{};
  std::array<double, machine::kLegCount> max_contact_force_n{};  ///< see min_contact_force_n
  /// Longest time each wheel had a load below the contact threshold.
  std::array<double, machine::kLegCount> longest_contact_loss_s{};
  double longest_contact_loss_max_s = 0.0;  ///< the largest of longest_contact_loss_s
  /// Largest |flexion cylinder force| measured per leg, and its ratio to the limit.
  std::array<double, machine::kLegCount> max_flexion_force_n{};
  double max_flexion_force_ratio = 0.0;  ///< largest of max_flexion_force_n / the cylinder limit
  /// Flexion range used per leg (min, max joint angle seen).
  std::array<double, machine::kLegCount> flexion_min_rad{};
  std::array<double, machine::kLegCount> flexion_max_rad{};  ///< see flexion_min_rad
  int force_saturated_cycles = 0;    ///< a commanded flexion force at the cylinder limit
  int flexion_stop_cycles = 0;       ///< a flexion joint within 0.02 rad of its stop
  int vertical_leg_cycles = 0;       ///< a leg within 0.1 rad of vertical (no vertical force authority)
  int solver_failures = 0;           ///< cycles the force distribution QP failed (fallback used)
  int wrench_shortfall_cycles = 0;   ///< achieved roll/pitch torque < 50 % of the desired (constraints bind)
};

/// Accumulates BalanceStats over a run from the machine state (and the balancer output if
/// one ran). Proprioceptive quantities only, plus the simulator's measured wheel loads.
class BalanceMonitor {
 public:
  /// A monitor counting a wheel as off the ground below `contact_threshold_n` (N) of load.
  explicit BalanceMonitor(const machine::HeapKinematics& kinematics, double contact_threshold_n = 1000.0);
  /// Clears the accumulated figures.
  void reset();
  /// One control cycle; `out` is the balancer output sent this cycle (nullptr: legs held).
  void add(const machine::MachineState& state, double dt_s, const BalanceOutput* out = nullptr) noexcept;
  /// The figures accumulated so far.
  BalanceStats stats() const;

 private:
  machine::HeapKinematics kin_;
  double threshold_n_;
  BalanceStats s_;
  double sum_roll2_ = 0.0;
  double sum_pitch2_ = 0.0;
  std::array<double, machine::kLegCount> loss_now_s_{};
};

}  // namespace sylva::control
