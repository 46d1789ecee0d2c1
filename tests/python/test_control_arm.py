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


def test_arm_plan_turns_the_free_way_with_the_checkers_3d_pose_and_clearance():
    # The cabin at -1.57 rad after a scan, the tree at -1.0 rad 4.5 m out, a neighbour 3.0 m
    # out at -1.285 rad between them: the open jaws meet it the short way, so the plan turns
    # the long way round (cabin_turn_rad about -5.71); a negative clearance is refused.
    from sylva import core
    rc = planning.ArmPlannerConfig()
    arm = machine.ArmJoints()
    arm.boom_rad, arm.dipper_rad, arm.telescope_m = rc.retract_boom_rad, rc.retract_dipper_rad, rc.retract_telescope_m
    base = core.Pose2(10.0, 5.0, 0.3)
    bearing, cabin = -1.0, -1.57
    tree_in_base = [4.5 * math.cos(bearing), 4.5 * math.sin(bearing), 0.0]
    tree = np.asarray(base.transform(np.array(tree_in_base[:2])))
    neighbour = np.asarray(base.transform(np.array([3.0 * math.cos(-1.285), 3.0 * math.sin(-1.285)])))
    checker = planning.GrabManoeuvreChecker(machine.MachineModel.heap_default(),
                                            [planning.Trunk(tree, 0.2), planning.Trunk(neighbour, 0.2)])
    planner = planning.ArmPlanner()
    level = core.Pose3.from_rpy([base.x, base.y, 0.0], 0.0, 0.0, base.yaw_rad)
    r = planner.plan(cabin, arm, tree_in_base, 0.2, checker=checker, base_in_map=base, base_pose_in_map=level,
                     clearance_m=0.2, target_radius_m=0.2)
    assert r.ok(), r.reason
    assert r.cabin_turn_rad == pytest.approx(bearing - cabin - 2.0 * math.pi, abs=0.02)
    free = planner.plan(cabin, arm, tree_in_base, 0.2)
    assert free.ok() and free.cabin_turn_rad == pytest.approx(bearing - cabin, abs=0.02)
    with pytest.raises(ValueError):
        planner.plan(cabin, arm, tree_in_base, 0.2, checker=checker, base_in_map=base, clearance_m=-0.1)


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


def test_arm_plan_keeps_the_arm_off_a_leaning_stem_from_python():
    # A stem 4.5 m ahead leaning 0.08 rad towards the machine: the plan grasps on its axis,
    # higher than on an upright stem, so that the arm behind the gripper keeps stem_clearance_m
    # off it (the plan's figure also covers the extension and the stem tipped tipping_margin_rad
    # further); ArmPlanner.stem_clearance at the grasp pose gives at least that figure. Leaning
    # 0.25 rad, no grasp keeps the dipper out of the stem: refused, naming the link. The
    # settings are validated by name.
    planner = planning.ArmPlanner()
    rc = planner.config
    arm = machine.ArmJoints()
    arm.boom_rad, arm.dipper_rad, arm.telescope_m = rc.retract_boom_rad, rc.retract_dipper_rad, rc.retract_telescope_m
    base_point = np.array([4.5, 0.0, 0.0])

    def leaning(lean):
        return np.array([-math.sin(lean), 0.0, math.cos(lean)])

    axis = leaning(0.08)
    r = planner.plan(0.0, arm, base_point, 0.2, stem_axis_in_base=axis)
    assert r.ok(), r.reason
    assert r.stem_clearance_m >= rc.stem_clearance_m - 1e-9
    upright = planner.plan(0.0, arm, base_point, 0.2)
    assert upright.ok() and r.grasp_height_m > upright.grasp_height_m + 0.2
    g = np.asarray(r.grasp_pose.translation)
    on_axis = base_point + axis * (g[2] / axis[2])  # the axis point at the grasp's height
    assert np.linalg.norm(g[:2] - on_axis[:2]) <= rc.reach_tolerance_m + 1e-6
    q = r.trajectory.final_position()
    grasp = machine.ArmJoints()
    grasp.boom_rad, grasp.dipper_rad, grasp.telescope_m = q[1], q[2], q[3]
    assert planner.stem_clearance(q[0], grasp, base_point, axis, 0.2) >= r.stem_clearance_m - 1e-6
    refused = planner.plan(0.0, arm, base_point, 0.2, stem_axis_in_base=leaning(0.25))
    assert refused.status == planning.ArmPlanStatus.COLLISION
    assert "dipper's surface" in refused.reason, refused.reason
    for field, bad in (("stem_clearance_m", -0.1), ("tipping_margin_rad", float("nan")), ("gripper_zone_m", -1.0)):
        cfg = planning.ArmPlannerConfig()
        setattr(cfg, field, bad)
        with pytest.raises(ValueError, match=field):
            planning.ArmPlanner(machine.HeapKinematics(), cfg)
