# HEAP (Menzi Muck M545): the one file that describes the machine.
#  - top level: geometry for planning and control (sylva::machine::MachineModel,
#    MachineModel::fromYaml);
#  - `kinematics:` masses, leg/cabin/arm kinematics, cylinders, pump and actuator models
#    (sylva::machine::HeapKinematicsConfig, HeapKinematicsConfig::fromYaml, the simulator).
# Both loaders read this whole file (each checks the other's part). Missing keys keep the
# defaults compiled into sylva (these same values); unknown keys are an error.
# Base frame: x forward, y left, z up, origin at the cabin's slewing axis on the ground.
# Footprints are flat [x0, y0, x1, y1, ...] polygons (vertices in order, not closed).
name: heap
# Path-planning footprint, 2.4 m wide (paper Sec. 9.2), 6.2 m long: the wheels' width over
# the tyres (track 1.9 m + tyre 0.5 m). Both loaders refuse footprints that do not contain
# the tyres (wheels straight, neutral flexion: they reach x -3.03 to 2.83 m, |y| 1.2 m).
path_footprint_xy: [3.1, 1.2, -3.1, 1.2, -3.1, -1.2, 3.1, -1.2]
# Approach-pose footprint, 4.8 m at its widest so the cabin can turn (paper Sec. 8.2/9.2).
approach_footprint_xy: [3.1, 1.2, 1.4, 2.4, -1.4, 2.4, -3.1, 1.2, -3.1, -1.2, -1.4, -2.4, 1.4, -2.4, 3.1, -1.2]
# Farthest trunk axis from the slewing axis (paper Sec. 9.2 "reach of about 8 m"): the arm
# plans and tracks grasps to 7.97 m (ArmPlanner::graspReach, singularity margins) and takes a
# trunk up to 5 cm beyond that short of its axis; the stretched arm reaches 8.00 m.
arm_reach_m: 8.0
arm_min_reach_m: 3.0        # boom cannot fold closer than the cabin front
arm_slab_width_m: 1.2       # arm slab width (0.9 m arm + margin), paper Sec. 8.2
arm_height_m: 1.5           # boom height above ground when grabbing
# The retracted arm (kinematics retract_*) ahead of the slewing axis, its open jaws (the
# gripper at 2.45 m + 0.45 m): measured on the kinematics, the loaders refuse a value 5 cm or
# more off it, or a retracted arm outside path_footprint_xy.
arm_retracted_reach_m: 2.9
turning_radius_m: 8.3       # paper Sec. 8.2
length_m: 6.2
width_m: 2.4
height_m: 3.2
cabin_swing_radius_m: 2.0   # tail swing of the slewing cabin
cabin_bottom_height_m: 1.0
cabin_top_height_m: 3.2
# Kinematics and hydraulics. Public M545 figures: ~12 t, four legs (flexion, abduction,
# steering, driven wheel), cabin turning 360 deg, boom/dipper/telescope arm, control at 100 Hz.
kinematics:
  chassis_mass_kg: 6200
  cabin_mass_kg: 2800
  arm_mass_kg: 1000
  leg_mass_kg: 250
  wheel_mass_kg: 250
  chassis_inertia_kgm2: [3000, 13400, 15400]   # box 5 x 2.2 x 1 m of 6.2 t
  # Legs in LF, RF, LR, RR order: hip joint [x, y, z] in base (wheel base ~4.8 m, track ~1.9 m)
  leg_mount_xyz: [1.6, 0.95, 1.65, 1.6, -0.95, 1.65, -1.8, 0.95, 1.65, -1.8, -0.95, 1.65]
  leg_length_m: 1.3             # hip to wheel centre
  wheel_radius_m: 0.55          # ~1.1 m forestry tyres
  wheel_width_m: 0.5            # the simulator's tyre where it meets trunks; see path_footprint_xy
  front_flexion_neutral_rad: -0.55   # front wheels ahead of the hips
  rear_flexion_neutral_rad: 0.55     # rear wheels behind the hips
  flexion_min_rad: -1.2
  flexion_max_rad: 1.2
  abduction_limit_rad: 0.3      # abduction is not used by the controllers (paper Sec. 7.1)
  steering_limit_rad: 0.6       # ~34 deg all-wheel steering
  steering_rate_radps: 0.4
  max_speed_mps: 1.5
  max_accel_mps2: 0.5
  flexion_lever_m: 0.45         # flexion joint torque = cylinder force * lever
  flexion_max_force_n: 400000
  cabin_yaw_rate_radps: 0.6     # slewing speed (~6 rpm)
  # Cabin body (with counterweight) as a box in the cabin frame: centre x, length, width, bottom, height
  cabin_body_x_m: -0.5          # 0.5 m behind the slewing axis: tail corners 1.84 m out
  cabin_body_length_m: 2.2
  cabin_body_width_m: 1.8
  cabin_body_bottom_z_m: 1.8
  cabin_body_height_m: 1.4
  # Arm: stretched reach 0.55 + 3.6 + 2.5 + 1.35 = 8.0 m at 1.4 m gripper height (paper Sec. 9.2)
  boom_pivot_x_m: 0.55
  boom_pivot_z_m: 2.2
  boom_length_m: 3.6
  dipper_length_m: 2.5
  telescope_max_m: 1.35
  gripper_drop_m: 0.8
  boom_min_rad: -0.9
  boom_max_rad: 1.2
  dipper_min_rad: -2.7
  dipper_max_rad: 0.1
  gripper_yaw_limit_rad: 3.14159
  gripper_jaw_span_m: 0.9       # open jaws' distance: the gripper's 0.9 m width
  gripper_close_time_s: 2.0     # jaws fully open to closed
  # The arm's last 1.2 m before the tip is the gripper (its link, the open jaws): stems there
  # are grasped, not hit (the simulator's trunks do not collide with it; the arm planner keeps
  # the rest of the arm off the target stem). 1.2 m: the steepest dipper at grasp height.
  gripper_jaw_zone_m: 1.2
  # Links as capsules and the gripper as a sphere (the simulator's collision geoms)
  boom_radius_m: 0.2
  dipper_radius_m: 0.15
  telescope_radius_m: 0.11
  gripper_radius_m: 0.25
  # The retracted arm: the mission drives, swings and scans with it, the simulator starts
  # with it, the arm planner's retract_* must equal it. Gripper 2.45 m ahead at 2.22 m.
  retract_boom_rad: 1.15
  retract_dipper_rad: -2.55
  retract_telescope_m: 0.0
  # Cylinders: l(q) = sqrt(a^2 + b^2 - 2 a b cos(q + offset)); lever_a_m = 0 is linear
  boom_cylinder:
    lever_a_m: 1
    lever_b_m: 1.6
    offset_rad: 1.5
    bore_m: 0.16
    rod_m: 0.09
    stroke_min_m: 0.95
    stroke_max_m: 2.55
    max_speed_mps: 0.3
    max_pressure_pa: 35000000   # 350 bar
  dipper_cylinder:
    lever_a_m: 0.7
    lever_b_m: 1.5
    offset_rad: 2.9
    bore_m: 0.14
    rod_m: 0.08
    stroke_min_m: 0.85
    stroke_max_m: 2.25
    max_speed_mps: 0.35
    max_pressure_pa: 35000000
  telescope_cylinder:
    lever_a_m: 0
    lever_b_m: 0
    offset_rad: 0
    bore_m: 0.1
    rod_m: 0.06
    stroke_min_m: 2
    stroke_max_m: 3.35
    max_speed_mps: 0.4
    max_pressure_pa: 35000000
  pump_flow_max_m3ps: 0.005     # 300 l/min for the arm
  # Valve-controlled actuator models used by the simulator (delay, lag, rate limit)
  steering_actuator:
    delay_s: 0.04
    time_constant_s: 0.08
    max_rate: 0.4
  arm_actuator:
    delay_s: 0.04
    time_constant_s: 0.08
    max_rate: 1
  cabin_actuator:
    delay_s: 0.05
    time_constant_s: 0.2
    max_rate: 0.5
  control_rate_hz: 100          # paper Sec. 4.1
