"""The machine file holds one retracted arm, and the path footprint must hold it."""
import pytest

from sylva import machine


def test_the_retracted_arm_is_measured_on_the_kinematics_and_refused_outside_the_footprint(tmp_path):
    kin = machine.HeapKinematics()
    model = machine.MachineModel.heap_default()
    arm = kin.arm_outline(kin.retract_pose())
    assert arm.farthest_part == "open jaws"
    assert arm.ahead_m == pytest.approx(kin.gripper_in_cabin(kin.retract_pose())[0] + 0.45, abs=1e-9)
    assert model.arm_retracted_reach_m == pytest.approx(arm.ahead_m, abs=0.05)
    machine.require_retracted_arm_in_footprint(model, kin)  # the shipped machine holds its arm
    cfg = machine.HeapKinematicsConfig()
    cfg.retract_boom_rad, cfg.retract_dipper_rad = 0.6, -2.0  # a transport pose: the dipper 3.9 m ahead
    with pytest.raises(ValueError, match=r"mine: MachineModel\.path_footprint_xy .*retracted arm.*retract_boom_rad 0\.600"):
        machine.require_retracted_arm_in_footprint(model, machine.HeapKinematics(cfg), "mine")
    f = tmp_path / "short.yaml"
    f.write_text("arm_retracted_reach_m: 2.4\n")
    with pytest.raises(ValueError, match=r"short\.yaml: MachineModel\.arm_retracted_reach_m \(2\.400 m\) disagrees"):
        machine.MachineModel.from_yaml_file(str(f))
    with pytest.raises(ValueError, match=r"arm_retracted_reach_m \(2\.400 m\) disagrees"):
        machine.HeapKinematicsConfig.from_yaml_file(str(f))


def test_a_planner_built_in_code_holds_its_model_to_the_kinematics_retracted_arm():
    """HarvestPlanner checks a model and kinematics built in code as the loaders check the
    machine file: a retracted arm past the path footprint, or a swing check arm other than the
    retracted arm, is refused naming the input."""
    import numpy as np
    from sylva import mapping, planning

    grid = mapping.GridMap(np.array([0.0, 0.0]), 0.2, 100, 100)
    grid.set("occupancy", np.zeros((100, 100), dtype=np.float32))
    cfg = planning.HarvestPlannerConfig()
    planning.HarvestPlanner(grid, cfg)  # HEAP's model and kinematics hold their arm
    kin = machine.HeapKinematicsConfig()
    kin.retract_boom_rad, kin.retract_dipper_rad = 0.6, -2.0
    with pytest.raises(ValueError, match=r"HarvestPlanner: MachineModel\.path_footprint_xy .*retract_boom_rad 0\.600"):
        planning.HarvestPlanner(grid, cfg, None, kin)
    swings = cfg.approach_swings
    swings.arm_dipper_rad = -2.4
    cfg.approach_swings = swings
    with pytest.raises(ValueError, match=r"approach_swings: .*arm_dipper_rad -2\.4000.*kinematics\.retract_boom_rad 1\.1500"):
        planning.HarvestPlanner(grid, cfg)
