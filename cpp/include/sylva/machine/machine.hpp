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
enum class Leg : int { LeftFront = 0, RightFront = 1, LeftRear = 2, RightRear = 3 };
constexpr int kLegCount = 4;

/// Operating mode. Autonomous commands only take effect in Autonomous mode.
enum class MachineMode : std::uint8_t { Manual = 0, Autonomous = 1, SafeStop = 2, Fault = 3 };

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
  double boom_rad = 0.0;
  double dipper_rad = 0.0;
  double telescope_m = 0.0;
  double gripper_roll_rad = 0.0;
  double gripper_pitch_rad = 0.0;
  double gripper_yaw_rad = 0.0;
  double gripper_opening = 1.0;  ///< 1 = fully open, 0 = closed
  std::array<double, 3> velocity{0.0, 0.0, 0.0};            ///< boom, dipper (rad/s), telescope (m/s)
  std::array<double, 3> cylinder_force_n{0.0, 0.0, 0.0};    ///< boom, dipper, telescope cylinders
};

struct ImuReading {
  double roll_rad = 0.0;
  double pitch_rad = 0.0;
  std::array<double, 3> angular_velocity_radps{0.0, 0.0, 0.0};
  std::array<double, 3> linear_acceleration_mps2{0.0, 0.0, 9.81};
};

struct MachineState {
  double time_s = 0.0;                 ///< machine time (simulated time in the simulator)
  Pose3 base_pose;                     ///< base pose estimate in the map frame
  double forward_speed_mps = 0.0;      ///< base speed along its x axis, signed
  double yaw_rate_radps = 0.0;
  std::array<LegState, kLegCount> legs{};
  double cabin_yaw_rad = 0.0;          ///< cabin turn relative to the chassis
  double cabin_yaw_rate_radps = 0.0;
  ArmState arm;
  ImuReading imu;                      ///< chassis IMU
  MachineMode mode = MachineMode::Manual;
  std::uint32_t faults = kFaultNone;   ///< MachineFault bits
  bool valid = false;                  ///< false until a complete state has been received
};

enum class GripperCommand : std::uint8_t { Hold = 0, Open = 1, Close = 2 };

struct MachineCommand {
  std::array<double, kLegCount> steering_rad{0.0, 0.0, 0.0, 0.0};
  double wheel_speed_mps = 0.0;                            ///< signed ground speed, + forward
  std::array<double, kLegCount> flexion_force_n{0.0, 0.0, 0.0, 0.0};  ///< chassis balancing output
  bool hold_legs = true;                                   ///< true: legs hold position, forces ignored
  double cabin_yaw_rate_radps = 0.0;
  std::array<double, 3> arm_velocity{0.0, 0.0, 0.0};       ///< boom, dipper (rad/s), telescope (m/s)
  std::array<double, 3> gripper_rate_radps{0.0, 0.0, 0.0}; ///< roll, pitch, yaw
  GripperCommand gripper = GripperCommand::Hold;
  MachineMode mode_request = MachineMode::Autonomous;

  /// The command that stops everything: zero speed and rates, legs held, gripper held.
  static MachineCommand safeStop() {
    MachineCommand c;
    c.mode_request = MachineMode::SafeStop;
    return c;
  }
};

/// One LiDAR sweep. Points are in the sensor frame with per-point timestamps.
struct LidarScan {
  std::string sensor_id;
  double stamp_s = 0.0;      ///< machine time of the start of the sweep
  Pose3 sensor_in_base;      ///< extrinsic calibration (for the cabin LiDARs: at cabin yaw 0)
  PointCloud points;
};

enum class CommandStatus : std::uint8_t {
  Accepted = 0,   ///< sent as given
  Clamped = 1,    ///< sent after clamping to the machine's limits
  Rejected = 2,   ///< not sent: not in autonomous mode, safe stop active, or a fault
};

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
