"""Scenario: ``sylva map`` and ``sylva detect --mode stand`` with their defaults on
sylva::sim stands (a 30 m alley stand; a 24 m stand on a 30 % slope), scored against the
simulator's ground truth with the same definitions and targets as the independent stand
model and the real files (sylva.evaluation.scoring; 0.1 m cells)."""
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))

from stand_accuracy_setup import pool_tests  # noqa: E402

POOLS = ("sim", "sim_slope30")
EXPECTED_FAILURES = {}


result, test_every_case_ran_and_has_truth_to_score, test_target = pool_tests(
    POOLS, EXPECTED_FAILURES, min_true_stems=20, min_ground_cells=20000)
