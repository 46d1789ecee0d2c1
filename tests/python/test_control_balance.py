"""Python bindings of the chassis balancer (sylva.control.ChassisBalancer) and the balance evaluation."""
import numpy as np
import pytest

from sylva import control, machine
from sylva.evaluation import balance


def _neutral_contacts(kin):
    return np.array([kin.contact_point(leg, kin.neutral_flexion(leg))
                     for leg in (machine.Leg.LEFT_FRONT, machine.Leg.RIGHT_FRONT,
                                 machine.Leg.LEFT_REAR, machine.Leg.RIGHT_REAR)])


def test_distribute_carries_the_weight_with_unilateral_contacts():
    kin = machine.HeapKinematics()
    b = control.ChassisBalancer(kin)
    w = np.zeros(6)
    w[2] = kin.config.total_mass_kg() * 9.81
    w[3] = 2.0e4  # some roll torque: the left wheels (y > 0) carry more
    out = b.distribute(w, _neutral_contacts(kin))
    assert out.solver_ok
    f = out.contact_forces_n
    assert f.shape == (4, 3)
    assert np.all(f[:, 2] >= b.config.min_contact_force_n - 1.0)
    assert f[:, 2].sum() == pytest.approx(w[2], rel=1e-3)
    assert f[0, 2] > f[1, 2]
    with pytest.raises(ValueError):
        b.distribute(w, np.zeros((3, 3)))


def test_balancer_config_yaml_and_follower_switch():
    cfg = control.PathFollowerConfig()
    assert cfg.balance_chassis is False  # the tracking experiments drive with held legs
    cfg.balance_chassis = True
    cfg.balancer.height_ref_m = 1.5
    back = control.PathFollowerConfig.from_yaml(cfg.to_yaml())
    assert back.balance_chassis and back.balancer.height_ref_m == pytest.approx(1.5)
    with pytest.raises(ValueError):
        control.ChassisBalancerConfig.from_yaml("friction_coefficient: 0\n")


def test_simulate_drive_checks_obstacles_and_reports_balance():
    path = control.TrackingPath([control.TrackingSegment(1, balance._straight(3.0))])
    with pytest.raises(ValueError):
        control.simulate_drive(path, obstacles=[1.0, 2.0, 0.3])  # not [x, y, r, h] quadruples
    res = control.simulate_drive(path)
    b = res["balance"]
    assert b["samples"] > 100
    assert b["roll_rms_deg"] < 0.5 and b["pitch_rms_deg"] < 0.5  # flat ground, legs held
    assert b["longest_contact_loss_max_s"] == 0.0
    assert min(b["min_contact_force_n"]) > 1.0e4  # every wheel carries part of the 12 t


def test_limiting_factor_reads_the_counters():
    t = {"balancer": True, "samples": 100, "force_saturated_cycles": 0, "flexion_stop_cycles": 50,
         "vertical_leg_cycles": 0, "wrench_shortfall_cycles": 0,
         "flexion_min_rad": [-0.6, -0.6, 0.5, 0.5], "flexion_max_rad": [-0.5, -0.5, 1.15, 0.6]}
    assert "stop" in balance.limiting_factor(t)
    assert "LR flexion near its stop" in balance.limiting_factor(t)
    assert balance.limiting_factor(dict(t, balancer=False)).startswith("legs held")
