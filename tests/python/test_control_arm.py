"""Python bindings of the arm: sylva.planning.ArmPlanner and sylva.control.ArmIk / ArmController."""
import math

import numpy as np
import pytest

from sylva import control, machine, planning


def _folded():
    q = machine.ArmJoints()
    q.boom_rad, q.dipper_rad, q.telescope_m = 0.6, -2.0, 0.0
    return q


def test_arm_plan_has_three_stages_and_stays_within_limits():
    planner = planning.ArmPlanner()
    r = planner.plan(0.0, _folded(), [0.0, -5.0, 0.0], 0.2)
    assert r.ok(), r.reason
    assert r.status_name == "ok"
    t = r.trajectory
    starts = [t.stage_start(s) for s in (planning.ArmStage.RETRACT, planning.ArmStage.TURN, planning.ArmStage.EXTEND)]
    assert starts[0] == 0.0 and starts[0] < starts[1] < starts[2] < t.duration()
    assert planner.limit_ratio(t) <= 1.0 + 1e-6
    a = t.sample_array(0.1)
    assert a.shape[1] == 12
    assert a[-1, 1] == pytest.approx(-math.pi / 2, abs=1e-9)  # the cabin faces the tree
    np.testing.assert_allclose(r.grasp_pose.translation, [0.0, -5.0, planner.config.grasp_height_m], atol=1e-6)


def test_arm_plan_statuses_and_bad_input():
    planner = planning.ArmPlanner()
    assert planner.plan(0.0, _folded(), [12.0, 0.0, 0.0], 0.2).status == planning.ArmPlanStatus.OUT_OF_REACH
    assert planner.plan(0.0, _folded(), [5.0, 0.0, 0.0], 0.8).status == planning.ArmPlanStatus.TRUNK_TOO_THICK
    with pytest.raises(ValueError):
        planner.plan(0.0, _folded(), [5.0, 0.0, 0.0], -0.1)
    cfg = planning.ArmPlannerConfig()
    cfg.linear_speed_mps = 0.3
    assert planning.ArmPlannerConfig.from_yaml(cfg.to_yaml()).linear_speed_mps == pytest.approx(0.3)
    with pytest.raises(ValueError):
        planning.ArmPlannerConfig.from_yaml("limit_fraction: 0\n")


def test_arm_ik_respects_the_pump_flow():
    ik = control.ArmIk()
    kin = machine.HeapKinematics()
    q = machine.ArmJoints()
    q.boom_rad, q.dipper_rad, q.telescope_m = 0.3, -1.4, 0.5
    ref = control.ArmIkReference()
    ref.position = np.asarray(kin.gripper_in_base(0.0, q).translation) + [2.0, 0.0, 1.0]
    ref.velocity = [3.0, 0.0, 2.0]
    out = ik.solve(0.0, q, ref, 0.01)
    assert out.status == control.ArmIkStatus.LIMITED
    assert out.flow_m3ps <= ik.config.limit_fraction * kin.config.pump_flow_max_m3ps * (1 + 1e-4)
    ref.position = [float("nan"), 0.0, 0.0]
    assert ik.solve(0.0, q, ref, 0.01).status == control.ArmIkStatus.SOLVER_FAILED


def test_simulated_grab_reaches_the_grasp_pose():
    res = control.simulate_grab([3.5, 1.0, 0.0], 0.2)
    assert res["plan_status"] == "ok", res["plan_reason"]
    tr = res["tracking"]
    assert tr["status"] == "reached"
    assert tr["final_position_error_m"] < 0.05
    assert tr["final_yaw_error_rad"] < math.radians(3.0)
    assert tr["max_cylinder_speed_ratio"] <= 1.0 and tr["max_flow_ratio"] <= 1.0
    assert tr["gripper_closed"]
    assert tr["samples"].shape[1] == 14
