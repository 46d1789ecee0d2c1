"""Scenario: map simulated stands with understory clutter and check the mapping accuracy
targets against the simulator's ground truth, on the stand's own bounds (0.1 m cells):
ground RMSE <= 0.05 m where cells hold ground returns, <= 1% of those off by > 0.25 m,
>= 99% of trunk cells (DBH >= 0.2 m) obstacles, >= 98% of open flat ground free.

All four targets are met and asserted as stated. With sparse ground under overhangs, branches
and bushes, no stem fill from floating chains and no stem circle over ground returns, the
ground RMSE is 0.0064 m (seed 3) and 0.0054 m (seed 4), so it is also held to a regression
bound well below the target. The same stands through the sylva map verb, with the definitions
shared by sylva::sim, sylva.standgen and the real files: test_stand_accuracy_sim.py.
"""
import pytest

from sylva.evaluation.mapping import TARGETS, simulate_and_evaluate

REGRESSION_GROUND_RMSE_M = 0.02        # target 0.05; measured 0.0064 (seed 3) / 0.0054 (seed 4)
NO_RETURN_OFF_FRACTION = 0.01          # unrepaired no-return cells off by > 0.25 m; measured 0.35 % / 0.28 %


@pytest.mark.parametrize("seed,clutter,layout", [(3, "medium", "alley"), (4, "medium", "unstructured")])
def test_mapping_accuracy_on_a_cluttered_stand(seed, clutter, layout):
    s = simulate_and_evaluate(seed=seed, size_m=(24.0, 24.0), density=0.14, layout=layout, clutter=clutter)
    assert s["ground_cells_with_returns"] > 20000, s
    assert s["trunk_cells"] > 50, s
    assert s["ground_rmse_m"] <= TARGETS["ground_rmse_m"], s
    assert s["ground_outlier_fraction"] <= TARGETS["ground_outlier_fraction"], s
    assert s["trunk_obstacle_fraction"] >= TARGETS["trunk_obstacle_fraction"], s
    assert s["open_ground_free_fraction"] >= TARGETS["open_ground_free_fraction"], s
    assert s["ground_rmse_m"] <= REGRESSION_GROUND_RMSE_M, s
    assert s["no_return_ground_cells_off_by_0_25m"] <= NO_RETURN_OFF_FRACTION * s["ground_cells"], s
