"""sylva.machine.Machine: the one Python base of every machine (simulated, over CAN)."""
import pytest

from sylva import hardware, machine, sim


def test_simulated_machine_is_a_machine_and_takes_dict_commands():
    m = sim.SimulatedMachine(sim.SimulatedMachineConfig())
    assert isinstance(m, machine.Machine)
    assert m.control_period_s == pytest.approx(0.01)
    t0 = m.state()["time_s"]
    status = m.send_command({"wheel_speed_mps": 0.0, "steering_rad": [0.0, 0.0, 0.0, 0.0]})
    assert status in (0, 1, 2)
    assert m.advance()
    assert m.state()["time_s"] == pytest.approx(t0 + 0.01, abs=1e-6)


def test_unknown_or_malformed_command_fields_name_the_field():
    m = sim.SimulatedMachine(sim.SimulatedMachineConfig())
    with pytest.raises(ValueError, match="wheel_speed"):
        m.send_command({"wheel_speed": 1.0})
    with pytest.raises(ValueError, match="steering_rad needs 4"):
        m.send_command({"steering_rad": [0.0, 0.0]})


def test_can_machine_is_a_machine():
    bus = hardware.VirtualCanBus(hardware.VirtualCanBusConfig())
    m = hardware.HeapCanMachine(bus.create_node("sylva"), hardware.load_heap_dbc())
    assert isinstance(m, machine.Machine)
    assert m.lidar_ids() == []


def test_simulator_behind_the_can_bus(tmp_path):
    plant = sim.SimulatedMachine(sim.SimulatedMachineConfig())
    cfg = hardware.CanBridgeConfig()
    cfg.record_path = str(tmp_path / "bus.log")
    bridged = hardware.CanBridgedMachine(plant, cfg)
    assert isinstance(bridged, machine.Machine)
    assert bridged.state()["mode"] == 1  # comes up autonomous
    for _ in range(300):
        bridged.send_command({"wheel_speed_mps": 0.8})
        assert bridged.advance()
    assert bridged.state()["forward_speed_mps"] == pytest.approx(0.8, abs=0.05)
    assert bridged.can_machine.diagnostics()["safe_stops"] == 0
    assert bridged.frames_recorded > 300
    del bridged
    assert len(hardware.read_candump_log(str(tmp_path / "bus.log"))) > 300
