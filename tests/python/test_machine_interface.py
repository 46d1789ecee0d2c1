"""sylva.machine.Machine: the one Python interface of every machine (simulated, over CAN), with
the C++ command (sylva.machine.MachineCommand) and its status (sylva.machine.CommandStatus)."""
import numpy as np
import pytest

from sylva import hardware, machine, sim
from sylva.machine import CommandStatus, GripperCommand, MachineCommand, MachineMode


def close_gripper_while_driving(m, seconds):
    """A script written against sylva.machine.Machine only: drive at 0.5 m/s closing the
    gripper. Returns the statuses of the commands and the last state."""
    cmd = MachineCommand(wheel_speed_mps=0.5, gripper=GripperCommand.CLOSE)
    statuses = []
    for _ in range(int(round(seconds / m.control_period_s))):
        statuses.append(m.command(cmd))
        m.advance()
    return statuses, m.state()


def test_the_machines_inherit_one_command():
    # One definition (sylva.machine.Machine's) for every machine: no machine overrides it.
    for cls in (sim.SimulatedMachine, hardware.HeapCanMachine, hardware.CanBridgedMachine):
        assert issubclass(cls, machine.Machine)
        for name in ("state", "command", "advance", "operator_stop", "latest_scan", "lidar_ids"):
            assert name not in vars(cls), (cls.__name__, name)
    assert not hasattr(machine.Machine, "send_command")


def test_simulated_machine_takes_a_machine_command_and_returns_its_status():
    m = sim.SimulatedMachine(sim.SimulatedMachineConfig())
    assert isinstance(m, machine.Machine)
    assert m.control_period_s == pytest.approx(0.01)
    assert MachineMode(m.state()["mode"]) == MachineMode.AUTONOMOUS  # a state's mode is the enum's number
    t0 = m.state()["time_s"]
    status = m.command(MachineCommand(steering_rad=[0.0, 0.0, 0.0, 0.0]))
    assert status == CommandStatus.ACCEPTED
    assert m.advance()
    assert m.state()["time_s"] == pytest.approx(t0 + 0.01, abs=1e-6)
    assert m.command(MachineCommand(wheel_speed_mps=1e6)) == CommandStatus.CLAMPED
    assert m.command(MachineCommand(wheel_speed_mps=float("nan"))) == CommandStatus.REJECTED  # as the CAN machine
    assert m.command({"wheel_speed_mps": 0.2}) == CommandStatus.ACCEPTED  # the dict form


def test_a_gripper_command_reaches_the_simulator():
    m = sim.SimulatedMachine(sim.SimulatedMachineConfig())
    assert m.state()["arm"]["gripper_opening"] == pytest.approx(1.0)
    statuses, st = close_gripper_while_driving(m, 0.5)
    assert set(statuses) == {CommandStatus.ACCEPTED}
    assert st["arm"]["gripper_opening"] < 0.9
    m.command(MachineCommand(gripper="open"))
    m.run(20)
    assert m.state()["arm"]["gripper_opening"] > st["arm"]["gripper_opening"]


def test_a_mode_request_reaches_the_simulator():
    m = sim.SimulatedMachine(sim.SimulatedMachineConfig())
    assert m.state()["mode"] == int(MachineMode.AUTONOMOUS)
    manual = MachineCommand(wheel_speed_mps=0.5, mode_request=MachineMode.MANUAL)
    assert m.command(manual) == CommandStatus.REJECTED  # in manual mode the operator drives
    m.advance()
    assert m.state()["mode"] == int(MachineMode.MANUAL)
    assert m.command(MachineCommand(wheel_speed_mps=0.5)) == CommandStatus.ACCEPTED  # asks for AUTONOMOUS
    m.advance()
    assert m.state()["mode"] == int(MachineMode.AUTONOMOUS)
    m.command(MachineCommand.safe_stop())
    m.advance()
    assert m.state()["mode"] == int(MachineMode.SAFE_STOP)


def test_the_simulator_times_a_command_out_as_the_can_machine():
    # The same timeout as HeapCanMachine's: a command not renewed within it becomes zero motion.
    assert sim.SimulatedMachineConfig().command_timeout_s == hardware.HeapCanMachineConfig().command_timeout_s == 0.1
    m = sim.SimulatedMachine(sim.SimulatedMachineConfig())
    close_gripper_while_driving(m, 1.0)
    assert m.state()["forward_speed_mps"] > 0.4
    for _ in range(200):  # 2 s without a command
        assert m.advance()
    st = m.state()
    assert abs(st["forward_speed_mps"]) < 0.03
    assert MachineMode(st["mode"]) == MachineMode.AUTONOMOUS  # the mode stays
    closed = st["arm"]["gripper_opening"]
    m.run(50)  # nothing to renew
    assert m.state()["arm"]["gripper_opening"] == pytest.approx(closed)
    with pytest.raises(ValueError, match="command_timeout_s"):
        sim.SimulatedMachine(sim.SimulatedMachineConfig.from_yaml("command_timeout_s: 0.001"))


def test_the_same_script_drives_the_simulator_and_the_can_machine():
    # The simulator directly.
    _, sim_state = close_gripper_while_driving(sim.SimulatedMachine(sim.SimulatedMachineConfig()), 1.0)
    # The HEAP CAN machine on the virtual bus, the controller node's plant on the other side
    # (its own thread at 100 Hz, as a real controller runs beside sylva).
    bus = hardware.VirtualCanBus(hardware.VirtualCanBusConfig())
    dbc = hardware.load_heap_dbc()
    ctrl = hardware.HeapControllerNode(bus.create_node("controller"), dbc)
    can = hardware.HeapCanMachine(bus.create_node("sylva"), dbc)
    ctrl.start(0.01)
    try:
        statuses, can_state = close_gripper_while_driving(can, 1.0)
        assert can.command(MachineCommand(arm_velocity=[0.0, float("inf"), 0.0])) == CommandStatus.REJECTED
    finally:
        ctrl.stop()
    assert statuses[0] == CommandStatus.REJECTED and statuses[-1] == CommandStatus.ACCEPTED  # manual until granted
    for st in (sim_state, can_state):
        assert st["forward_speed_mps"] == pytest.approx(0.5, abs=0.1)
        assert st["arm"]["gripper_opening"] < 0.9
    assert can.diagnostics()["checksum_errors"] == 0


def test_every_field_round_trips_and_defaults_mirror_cpp():
    c = MachineCommand()
    assert c.to_dict() == {
        "steering_rad": (0.0, 0.0, 0.0, 0.0), "wheel_speed_mps": 0.0, "flexion_force_n": (0.0, 0.0, 0.0, 0.0),
        "hold_legs": True, "cabin_yaw_rate_radps": 0.0, "arm_velocity": (0.0, 0.0, 0.0),
        "gripper_rate_radps": (0.0, 0.0, 0.0), "gripper": GripperCommand.HOLD, "mode_request": MachineMode.AUTONOMOUS}
    given = {"steering_rad": (0.1, 0.2, -0.1, -0.2), "wheel_speed_mps": -0.4, "flexion_force_n": (1e4, 2e4, 3e4, 4e4),
             "hold_legs": False, "cabin_yaw_rate_radps": 0.3, "arm_velocity": (0.01, -0.02, 0.05),
             "gripper_rate_radps": (0.0, 0.0, 0.4), "gripper": GripperCommand.CLOSE, "mode_request": MachineMode.SAFE_STOP}
    assert MachineCommand(**given).to_dict() == given
    assert MachineCommand.from_dict(given).to_dict() == given
    c.arm_velocity = np.array([0.1, 0.2, 0.3])  # numpy arrays too
    assert c.arm_velocity == pytest.approx((0.1, 0.2, 0.3))
    assert "gripper=<GripperCommand.HOLD" in repr(c)
    assert MachineCommand.safe_stop().mode_request == MachineMode.SAFE_STOP


def test_bad_command_fields_are_value_errors_naming_the_field():
    m = sim.SimulatedMachine(sim.SimulatedMachineConfig())
    with pytest.raises(ValueError, match=r"unknown MachineCommand field 'wheel_speed' \(fields: steering_rad"):
        m.command({"wheel_speed": 1.0})
    with pytest.raises(ValueError, match=r"MachineCommand.steering_rad needs 4 numbers \(LF, RF, LR, RR\), got 2"):
        m.command({"steering_rad": [0.0, 0.0]})
    with pytest.raises(ValueError, match=r"MachineCommand.steering_rad needs 4 numbers .*got 3"):
        MachineCommand(steering_rad=[0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"MachineCommand.arm_velocity\[1\] must be a number, got str"):
        MachineCommand(arm_velocity=[0.0, "up", 0.0])
    with pytest.raises(ValueError, match=r"MachineCommand.wheel_speed_mps must be a number, got str"):
        MachineCommand(wheel_speed_mps="1.0")
    with pytest.raises(ValueError, match=r"MachineCommand.flexion_force_n needs 4 numbers .*got float"):
        MachineCommand(flexion_force_n=1.0)
    with pytest.raises(ValueError, match=r"MachineCommand.hold_legs must be True or False, got int"):
        MachineCommand(hold_legs=0)
    with pytest.raises(ValueError, match=r"MachineCommand.gripper must be a GripperCommand \(HOLD, OPEN, CLOSE\) "
                                         r"or its name, got 'squeeze'"):
        MachineCommand(gripper="squeeze")
    with pytest.raises(ValueError, match=r"MachineCommand.mode_request must be a MachineMode"):
        m.command({"mode_request": 1})
    c = MachineCommand()
    with pytest.raises(ValueError, match=r"MachineCommand.gripper_rate_radps needs 3 numbers"):
        c.gripper_rate_radps = [0.0]
    with pytest.raises(TypeError):
        MachineCommand(0.5)  # keyword arguments only: a bare number is no field


def test_can_machine_is_a_machine():
    bus = hardware.VirtualCanBus(hardware.VirtualCanBusConfig())
    m = hardware.HeapCanMachine(bus.create_node("sylva"), hardware.load_heap_dbc())
    assert isinstance(m, machine.Machine)
    assert m.lidar_ids() == []
    assert m.latest_scan("back") is None


def test_simulator_behind_the_can_bus(tmp_path):
    plant = sim.SimulatedMachine(sim.SimulatedMachineConfig())
    cfg = hardware.CanBridgeConfig()
    cfg.record_path = str(tmp_path / "bus.log")
    bridged = hardware.CanBridgedMachine(plant, cfg)
    assert isinstance(bridged, machine.Machine)
    assert bridged.state()["mode"] == int(MachineMode.AUTONOMOUS)  # comes up autonomous
    statuses, st = close_gripper_while_driving(bridged, 3.0)
    assert set(statuses[100:]) == {CommandStatus.ACCEPTED}
    assert st["forward_speed_mps"] == pytest.approx(0.5, abs=0.05)
    assert plant.state()["arm"]["gripper_opening"] < 0.5  # the gripper command crossed the bus
    assert bridged.can_machine.diagnostics()["safe_stops"] == 0
    assert bridged.frames_recorded > 300
    del bridged
    assert len(hardware.read_candump_log(str(tmp_path / "bus.log"))) > 300


def test_a_blocked_start_is_its_own_error_and_a_bad_config_is_not_one():
    # The demo reports StartBlocked as "the map does not show what blocks it"; a bad config
    # must stay a plain ValueError, never that report.
    mc = sim.SimulatedMachineConfig()
    mc.extra_cylinders = [0.5, 0.0, 0.3, 1.6]  # x, y, radius, height: into the chassis
    with pytest.raises(sim.StartBlocked, match=r"start \(0\.00, 0\.00, yaw 0\.00 rad\) is blocked"):
        sim.SimulatedMachine(mc)
    assert issubclass(sim.StartBlocked, ValueError)
    bad = sim.SimulatedMachineConfig()
    bad.timestep_s = -1.0
    with pytest.raises(ValueError, match="timestep_s") as raised:
        sim.SimulatedMachine(bad)
    assert not isinstance(raised.value, sim.StartBlocked)
