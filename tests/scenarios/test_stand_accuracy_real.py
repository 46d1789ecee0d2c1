"""Scenario: ``sylva map`` and ``sylva detect --mode stand`` with their defaults on the real
files of ../shared/data/real: the two hand-labelled plots (as published; the MLS plot on a
30 % slope; the TLS plot with heights above its ground), scored against the labels
(certain + probable stems pooled, 0.5 m match radius: recall >= 0.90, precision >= 0.95,
DBH RMSE <= 3 cm; every trunk >= 0.2 m an obstacle), and airborne files at 1 m cells
against their class 2 (ground RMSE <= 0.30 m, >= 90 % of the class-2 points covered).
The LAZ tiles need the LAZ reader; without it their cases are unavailable."""
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))

from stand_accuracy_setup import assert_cases_scored, assert_target, evaluate_pools, target_params  # noqa: E402

POOLS = ("real", "real_steep", "real_normalised", "als")
EXPECTED_FAILURES = {
    ("real", "recall"): "the stand detector misses labelled stems of both plots",
    ("real_steep", "recall"): "the stand detector misses stems of the sheared MLS plot",
    ("real_normalised", "recall"): "the stand detector misses stems of the normalised TLS plot",
    ("als", "ground_rmse_m"): "sylva map leaves every cell of lidr_topography.las at 1 m without elevation",
    ("als", "reference_points_covered_fraction"): "sylva map covers none of lidr_topography.las's ground points",
}


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return evaluate_pools(POOLS, str(tmp_path_factory.mktemp("real")), need_real=True)


def test_the_labelled_plots_ran_and_have_stems_to_score(result):
    assert_cases_scored(result, ("real", "real_steep", "real_normalised"), min_true_stems=10)


@pytest.mark.xfail(strict=True, raises=AssertionError, reason="no LAZ reader on main yet: the LAZ tiles cannot be read")
def test_every_airborne_file_can_be_read(result):
    assert_cases_scored(result, ("als",))


@pytest.mark.parametrize("pool,metric", target_params(POOLS, EXPECTED_FAILURES))
def test_target(result, pool, metric):
    assert_target(result, pool, metric)
