"""Python API of the state estimator and the estimating machine wrapper."""
import numpy as np
import pytest

from sylva import core, machine, mission, sim


def test_config_yaml_and_validation():
    c = mission.StateEstimatorConfig()
    c.gate_chi2 = 9.0
    back = mission.StateEstimatorConfig.from_yaml(c.to_yaml())
    assert back.gate_chi2 == 9.0
    c.sensor_in_cabin = [1.0]
    with pytest.raises(ValueError, match="sensor_in_cabin"):
        mission.StateEstimator(c)


def test_fixes_and_jump_rejection():
    est = mission.StateEstimator()
    est.reset(core.Pose2(1.0, 2.0, 0.0), 0.0, 0.0)
    assert est.localization == mission.LocalizationStatus.OK
    r = est.add_fix(0.0, core.Pose2(1.01, 2.0, 0.0))
    assert r.status == mission.FixStatus.ACCEPTED
    r = est.add_fix(0.0, core.Pose2(4.0, 2.0, 0.0))
    assert r.status == mission.FixStatus.REJECTED_JUMP and r.mahalanobis2 > 16.0
    e = est.estimate
    assert abs(e["pose"].x - 1.0) < 0.02
    assert e["fixes_rejected"] == 1 and e["localization"] == "ok"


def test_partial_fix_moves_the_estimate_only_across_its_direction():
    est = mission.StateEstimator()
    est.reset(core.Pose2(1.0, 2.0, 0.0), 0.0, 0.0)
    r = est.add_fix(0.0, core.Pose2(1.05, 2.03, 0.0), unconstrained_direction=np.array([1.0, 0.0, 0.0]))
    assert r.status == mission.FixStatus.ACCEPTED
    e = est.estimate
    assert abs(e["pose"].x - 1.0) < 1e-9 and e["pose"].y > 2.01
    with pytest.raises(TypeError):
        est.add_fix(0.0, core.Pose2(1.0, 2.0, 0.0), unconstrained_direction="x")


def test_estimating_machine_stops_when_localization_is_lost():
    simm = sim.SimulatedMachine()
    simm.inject_fault(sim.SimFault("localization_jump", start_s=0.5, jump=np.array([3.0, 0.0, 0.0])))
    m = mission.EstimatingMachine(simm)
    assert isinstance(m, machine.Machine)
    ok = True
    for _ in range(150):
        simm.command(machine.MachineCommand(wheel_speed_mps=1.0))
        ok = m.advance()
        if not ok:
            break
    assert not ok
    assert m.localization == mission.LocalizationStatus.LOST
    assert m.state()["faults"] & (1 << 8)
    # The estimate stayed with the truth, not with the jumped fix.
    assert abs(m.estimate["pose"].x - simm.true_pose().translation[0]) < 0.2
