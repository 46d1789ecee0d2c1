"""Python bindings of sylva.control (pure pursuit, Ackermann steering, simulated drive)."""
import math

import numpy as np
import pytest

import sylva
from sylva import control
from sylva.evaluation import tracking


def _line(x0, x1, y=0.0, direction=1, n=21):
    xs = np.linspace(x0, x1, n)
    yaw = 0.0 if (x1 - x0) * direction > 0 else math.pi
    return control.TrackingSegment(direction, np.column_stack([xs, np.full(n, y), np.full(n, yaw)]))


def test_tracking_path_from_arrays_and_cusps():
    path = control.TrackingPath([_line(0, 10), _line(10, 4, direction=-1, n=13)])
    assert path.cusp_count() == 1
    assert path.length() == pytest.approx(16.0)
    assert path.backward_length() == pytest.approx(6.0)
    assert path.distance_to([5.0, 0.3]) == pytest.approx(0.3)
    with pytest.raises(ValueError):
        control.TrackingSegment(2, np.zeros((3, 3)))
    with pytest.raises(ValueError):
        control.TrackingSegment(1, np.zeros((3, 2)))
    with pytest.raises(ValueError):
        control.TrackingPath([])


def test_pure_pursuit_steps_and_config_yaml():
    cfg = control.PurePursuitConfig()
    cfg.cusp_wait_s = 0.5
    again = control.PurePursuitConfig.from_yaml(cfg.to_yaml())
    assert again.cusp_wait_s == 0.5
    with pytest.raises(ValueError):
        control.PurePursuitConfig.from_yaml("lookahead_min_m: -1\n")
    pp = control.PurePursuit(cfg)
    pp.set_path(control.TrackingPath([_line(0, 10)]))
    out = pp.update(sylva.core.Pose2(0.0, 0.5, 0.0), 0.0, 0.0)
    assert out.status == "tracking"
    assert out.curvature_radpm < 0.0  # path is to the right of the machine
    assert out.speed_mps >= 0.0
    # Where the machine is from the goal (10, 0), along and across the path's end direction.
    assert out.goal_along_m == pytest.approx(-10.0)
    assert out.goal_across_m == pytest.approx(0.5)
    assert out.goal_distance_m == pytest.approx(math.hypot(10.0, 0.5))
    assert pp.last_output.goal_along_m == pytest.approx(-10.0)


def test_ackermann_clamps_within_limits():
    ack = control.AckermannSteering()
    s = ack.solve(1.0 / 10.0)
    assert not s.clamped and s.curvature_radpm == pytest.approx(0.1)
    assert s.steering_rad[0] > 0 > s.steering_rad[2]
    s = ack.solve(1.0)
    # Clamped by the QP (it may also move the centre, so it can exceed max_curvature, which
    # assumes the centre on the slewing axis) but never beyond a steering limit.
    assert s.clamped and 0.0 < s.curvature_radpm < 1.0
    assert max(abs(a) for a in s.steering_rad) <= 0.6 + 1e-9


def test_scenario_paths_have_the_paper_lengths():
    rng = np.random.default_rng(3)
    fwd = tracking.to_tracking_path(tracking.make_scenario_path("fwd", rng))
    assert fwd.length() == pytest.approx(55.0, abs=0.5) and fwd.cusp_count() == 0
    bck = tracking.to_tracking_path(tracking.make_scenario_path("bck", rng))
    assert bck.backward_length() == pytest.approx(57.0, abs=0.5)
    man = tracking.to_tracking_path(tracking.make_scenario_path("maneuvering", rng))
    assert 2 <= man.cusp_count() <= 7
    assert man.length() == pytest.approx(62.0, abs=6.0)


def test_simulate_drive_short_path():
    path = control.TrackingPath([_line(0, 6)])
    res = control.simulate_drive(path)
    assert res["status"] == "goal_reached"
    assert res["mean_error_m"] < 0.05
    traj = res["trajectory"]
    assert traj.shape[1] == 7 and traj[-1, 1] == pytest.approx(6.0, abs=0.3)
    with pytest.raises(ValueError):
        control.simulate_drive(path, friction="icy")


def test_simulated_machine_state_has_the_shared_machine_state_keys():
    # The CAN machine and the simulated machine return states through one converter.
    from sylva import sim

    state = sim.SimulatedMachine(sim.SimulatedMachineConfig()).state()
    for key in ("time_s", "pose", "legs", "arm", "imu", "mode", "faults", "valid"):
        assert key in state, key
    assert set(state["arm"]) >= {"boom_rad", "dipper_rad", "telescope_m", "gripper_opening"}
    assert len(state["legs"]) == 4 and "cylinder_pressure_pa" in state["legs"][0]
