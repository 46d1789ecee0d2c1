#pragma once
// The one interface between sylva's software and a machine, simulated or real: state in,
// commands out, LiDAR scans. sim::SimulatedMachine implements it on MuJoCo and
// hardware::HeapCanMachine implements it over the HEAP CAN bus, so the same mission
// code runs on both. Nothing here throws inside the control loop: command() and
// advance() report problems through status values and MachineState::faults.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "sylva/core/point_cloud.hpp"
#include "sylva/core/pose.hpp"

namespace sylva::machine {

/// Legs in a fixed order (REP 103 base frame: x forward, y left).
enum class Leg : int {
  LeftFront = 0,   ///< front left (LF)
  RightFront = 1,  ///< front right (RF)
  LeftRear = 2,    ///< rear left (LR)
  RightRear = 3,   ///< rear right (RR)
};
/// Number of legs (wheels).
constexpr int kLegCount = 4;

/// Operating mode. Autonomous commands only take effect in Autonomous mode.
enum class MachineMode : std::uint8_t {
  Manual = 0,      ///< the operator drives; commands are rejected
  Autonomous = 1,  ///< sylva's commands drive the machine
  SafeStop = 2,    ///< stopped and held until released (operator stop, watchdog)
  Fault = 3,       ///< a fault stopped the machine (see MachineState::faults)
};

/// Fault bits reported in MachineState::faults (a machine may set several).
enum MachineFault : std::uint32_t {
  kFaultNone = 0,
  kFaultStaleState = 1u << 0,        ///< no fresh state within the watchdog period
  kFaultMissedHeartbeat = 1u << 1,   ///< controller heartbeat missing
  kFaultBusOff = 1u << 2,            ///< CAN controller bus-off
  kFaultChecksum = 1u << 3,          ///< corrupted frames seen
  kFaultCounter = 1u << 4,           ///< rolling counter jumped (lost / repeated frames)
  kFaultOperatorStop = 1u << 5,      ///< operator stop pressed
  kFaultLimit = 1u << 6,             ///< a command was clamped to a machine limit
  kFaultActuatorStall = 1u << 7,     ///< an actuator does not follow its command
  kFaultLocalizationLost = 1u << 8,  ///< base pose estimate not trustworthy
};

/// Joint readings and loads of one leg (hip flexion and abduction, steering, wheel).
struct LegState {
  double flexion_rad = 0.0;        ///< hip flexion joint (chassis balancing)
  double abduction_rad = 0.0;      ///< abduction joint (not used by the controllers, paper Sec. 7.1)
  double steering_rad = 0.0;       ///< steering joint, + turns the wheel to the left
  double wheel_speed_radps = 0.0;  ///< wheel angular speed, + drives forward
  double flexion_force_n = 0.0;    ///< flexion cylinder force from its pressures
  double contact_force_n = 0.0;    ///< estimated vertical wheel load (0 = no contact)
  std::array<double, 2> cylinder_pressure_pa{0.0, 0.0};  ///< flexion cylinder piston / rod side
};

/// Arm joints of the planar boom-dipper-telescope arm and the gripper.
struct ArmState {
  double boom_rad = 0.0;           ///< boom angle from horizontal, + up
  double dipper_rad = 0.0;         ///< dipper angle relative to the boom, - folds down
  double telescope_m = 0.0;        ///< telescope extension
  double gripper_roll_rad = 0.0;   ///< gripper roll (hangs free; 0 = vertical)
  double gripper_pitch_rad = 0.0;  ///< gripper pitch (hangs free; 0 = vertical)
  double gripper_yaw_rad = 0.0;    ///< rotator angle relative to the cabin
  /// The jaw angle sensor: the jaws' distance as a fraction of the open span
  /// (HeapKinematicsConfig::gripper_jaw_span_m); 1 = fully open, 0 = closed. Jaws closing on a
  /// stem stop at its diameter, so a grab is judged from it (the HEAP bus's GripperState).
  double gripper_opening = 1.0;
  /// The jaws press on something: closing was stopped before the jaws met (the closing
  /// cylinder's pressure is up). The simulator reports it; the HEAP bus carries no gripper
  /// pressure, so HeapCanMachine leaves it false and a grab is judged from the opening alone.
  bool gripper_holding = false;
  std::array<double, 3> velocity{0.0, 0.0, 0.0};            ///< boom, dipper (rad/s), telescope (m/s)
  std::array<double, 3> cylinder_force_n{0.0, 0.0, 0.0};    ///< boom, dipper, telescope cylinders
};

/// The chassis IMU: attitude against gravity and body rates (base frame).
struct ImuReading {
  double roll_rad = 0.0;   ///< chassis roll about base x, + left side up
  double pitch_rad = 0.0;  ///< chassis pitch about base y, + nose down (REP 103)
  std::array<double, 3> angular_velocity_radps{0.0, 0.0, 0.0};       ///< body rates about base x, y, z
  std::array<double, 3> linear_acceleration_mps2{0.0, 0.0, 9.81};    ///< specific force along base x, y, z (gravity included)
};

/// Everything the machine reports in one control cycle.
struct MachineState {
  double time_s = 0.0;                 ///< machine time (simulated time in the simulator)
  Pose3 base_pose;                     ///< base pose estimate in the map frame
  double forward_speed_mps = 0.0;      ///< base speed along its x axis, signed
  double yaw_rate_radps = 0.0;         ///< base yaw rate, + counter-clockwise
  std::array<LegState, kLegCount> legs{};  ///< per leg, in Leg order
  double cabin_yaw_rad = 0.0;          ///< cabin turn relative to the chassis
  double cabin_yaw_rate_radps = 0.0;   ///< slewing rate, + counter-clockwise
  ArmState arm;                        ///< arm joints, velocities and cylinder forces
  ImuReading imu;                      ///< chassis IMU
  MachineMode mode = MachineMode::Manual;  ///< the operating mode
  std::uint32_t faults = kFaultNone;   ///< MachineFault bits
  bool valid = false;                  ///< false until a complete state has been received
};

/// What the gripper does (it is open loop).
enum class GripperCommand : std::uint8_t {
  Hold = 0,   ///< keep the jaws where they are
  Open = 1,   ///< open the jaws
  Close = 2,  ///< close the jaws (grab)
};

/// One control cycle's command to the machine.
struct MachineCommand {
  std::array<double, kLegCount> steering_rad{0.0, 0.0, 0.0, 0.0};  ///< steering angle per leg (Leg order), + left
  double wheel_speed_mps = 0.0;                            ///< signed ground speed, + forward
  std::array<double, kLegCount> flexion_force_n{0.0, 0.0, 0.0, 0.0};  ///< chassis balancing output
  bool hold_legs = true;                                   ///< true: legs hold position, forces ignored
  double cabin_yaw_rate_radps = 0.0;                       ///< slewing rate, + counter-clockwise
  std::array<double, 3> arm_velocity{0.0, 0.0, 0.0};       ///< boom, dipper (rad/s), telescope (m/s)
  std::array<double, 3> gripper_rate_radps{0.0, 0.0, 0.0}; ///< roll, pitch, yaw
  GripperCommand gripper = GripperCommand::Hold;           ///< the gripper's jaws
  MachineMode mode_request = MachineMode::Autonomous;      ///< the mode the command asks for

  /// The command that stops everything: zero speed and rates, legs held, gripper held.
  static MachineCommand safeStop() {
    MachineCommand c;
    c.mode_request = MachineMode::SafeStop;
    return c;
  }
};

/// One LiDAR sweep. Points are in the sensor frame with per-point timestamps.
struct LidarScan {
  std::string sensor_id;     ///< which LiDAR (Machine::lidarIds())
  double stamp_s = 0.0;      ///< machine time of the start of the sweep
  Pose3 sensor_in_base;      ///< extrinsic calibration (for the cabin LiDARs: at cabin yaw 0)
  PointCloud points;         ///< the returns in the sensor frame (m), timestamps in machine time (s)
};

/// What Machine::command() did with a command.
enum class CommandStatus : std::uint8_t {
  Accepted = 0,   ///< sent as given
  Clamped = 1,    ///< sent after clamping to the machine's limits
  Rejected = 2,   ///< not sent: not in autonomous mode, safe stop active, a fault, or a value not finite
};

/// A machine, simulated (sim::SimulatedMachine) or real (hardware::HeapCanMachine): state
/// in, commands out, LiDAR scans, one control cycle per advance(). Missions and
/// controllers use only this interface.
class Machine {
 public:
  virtual ~Machine() = default;
  /// Latest state (thread-safe copy).
  virtual MachineState state() const = 0;
  /// Queues the command for the next control cycle; never throws.
  virtual CommandStatus command(const MachineCommand& command) noexcept = 0;
  /// Advances one control cycle: the simulator integrates one period, a real machine
  /// waits for the next state update. Returns false on a fault or timeout.
  virtual bool advance() noexcept = 0;
  /// Control period in seconds (0.01 for the 100 Hz loop of the paper).
  virtual double controlPeriodS() const = 0;
  /// Identifiers of the LiDARs this machine has (e.g. "back", "cabin_left", "cabin_right").
  virtual std::vector<std::string> lidarIds() const = 0;
  /// Newest complete sweep of a LiDAR newer than `after_s`; false if none.
  virtual bool latestScan(const std::string& sensor_id, double after_s, LidarScan& scan) = 0;
  /// Operator stop: wins over everything until released.
  virtual void operatorStop(bool engaged) noexcept = 0;
};

}  // namespace sylva::machine
