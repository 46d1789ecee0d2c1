"""Scenario: ``sylva map`` and ``sylva detect --mode stand`` with their defaults on stands of
the independent stand model (sylva.standgen: a 40 m MLS-like stand, a 20 m TLS-like stand,
a 30 m stand with heights above the ground, a 30 m stand on a 30 % slope), scored against
its ground truth with the targets (0.1 m cells): recall >= 0.93, precision >= 0.97,
DBH RMSE <= 3 cm, ground inlier RMSE <= 0.05 m, <= 1 % of ground cells off by > 0.25 m, every
trunk >= 0.2 m an obstacle, >= 98 % of open ground free. See stand_accuracy_setup.py for
the expected failures."""
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))

from stand_accuracy_setup import pool_tests  # noqa: E402

POOLS = ("standgen", "standgen_slope30")
EXPECTED_FAILURES = {}


result, test_every_case_ran_and_has_truth_to_score, test_target = pool_tests(
    POOLS, EXPECTED_FAILURES, min_true_stems=20, min_ground_cells=20000)
