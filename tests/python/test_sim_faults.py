"""Python API of the simulator's fault injection."""
import math

import numpy as np
import pytest

from sylva import machine, sim


def test_fault_validation_and_events():
    m = sim.SimulatedMachine()
    with pytest.raises(ValueError, match="unknown simulator fault kind"):
        sim.SimFault("gremlins")
    with pytest.raises(ValueError, match="radius_m"):
        sim.SimFault("obstacle", radius_m=-1.0)
    with pytest.raises(ValueError, match="no ForestWorld"):
        m.inject_fault(sim.SimFault("hidden_tree", tree_id=0))
    with pytest.raises(ValueError, match="unknown fault id"):
        m.clear_fault(3)
    f = sim.SimFault("arm_stall", start_s=0.05, duration_s=0.1, arm_joint=1, label="dipper valve")
    assert f.kind == sim.SimFaultKind.ARM_STALL and f.kind_name == "arm_stall"
    fid = m.inject_fault(f)
    assert m.active_faults() == []
    m.run(10)
    assert m.active_faults() == [fid]
    m.run(20)
    assert m.active_faults() == []
    ev = [e.to_dict() for e in m.fault_events()]
    assert [e["active"] for e in ev] == [True, False]
    assert ev[0]["kind"] == "arm_stall" and ev[0]["label"] == "dipper valve"
    assert math.isclose(ev[0]["time_s"], 0.05, abs_tol=0.011)


def test_simulated_machine_is_a_machine_and_reports_a_dropout():
    m = sim.SimulatedMachine()
    assert isinstance(m, machine.Machine)
    m.inject_fault(sim.SimFault("localization_dropout", duration_s=2.0))
    assert m.command(machine.MachineCommand(wheel_speed_mps=1.0)) == machine.CommandStatus.ACCEPTED
    m.run(100)
    st = m.state()
    assert st["faults"] & (1 << 8)  # kFaultLocalizationLost
    assert m.true_pose().translation[0] > st["pose"].x + 0.05


def test_jump_offsets_the_reported_pose():
    m = sim.SimulatedMachine()
    m.inject_fault(sim.SimFault("localization_jump", jump=np.array([1.0, 2.0, 0.0])))
    m.run(3)
    st, p = m.state(), m.true_pose()
    assert st["pose"].x - p.translation[0] == pytest.approx(1.0, abs=1e-9)
    assert st["pose"].y - p.translation[1] == pytest.approx(2.0, abs=1e-9)
    assert st["faults"] & (1 << 8) == 0
