"""Scenario: ``sylva map`` and ``sylva detect --mode stand`` with their defaults on the real
files of ../shared/data/real: the two hand-labelled plots (as published; the MLS plot on a
30 % slope; the TLS plot with heights above its ground), scored against the labels
(certain + probable stems pooled, 0.5 m match radius: recall >= 0.90, precision >= 0.95,
DBH RMSE <= 3 cm; every trunk >= 0.2 m an obstacle), and airborne files at 1 m cells
against their class 2 (ground RMSE <= 0.30 m, >= 90 % of the class-2 points covered),
one LAS and one LAZ file."""
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))

from stand_accuracy_setup import assert_cases_scored, pool_tests  # noqa: E402

POOLS = ("real", "real_steep", "real_normalised", "als")
EXPECTED_FAILURES = {}


result, test_every_case_ran_and_has_truth_to_score, test_target = pool_tests(
    POOLS, EXPECTED_FAILURES, min_true_stems=10, need_real=True, harness_pools=("real", "real_steep", "real_normalised"))


def test_every_airborne_file_can_be_read(result):
    assert_cases_scored(result, ("als",))
