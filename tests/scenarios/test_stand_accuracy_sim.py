"""Scenario: ``sylva map`` and ``sylva detect --mode stand`` with their defaults on
sylva::sim stands (a 30 m alley stand; a 24 m stand on a 30 % slope), scored against the
simulator's ground truth with the same definitions and targets as the independent stand
model and the real files (sylva.evaluation.scoring; 0.1 m cells)."""
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))

from stand_accuracy_setup import assert_cases_scored, assert_target, evaluate_pools, target_params  # noqa: E402

POOLS = ("sim", "sim_slope30")
EXPECTED_FAILURES = {}


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return evaluate_pools(POOLS, str(tmp_path_factory.mktemp("sim")))


def test_every_case_ran_and_has_truth_to_score(result):
    assert_cases_scored(result, POOLS, min_true_stems=20, min_ground_cells=20000)


@pytest.mark.parametrize("pool,metric", target_params(POOLS, EXPECTED_FAILURES))
def test_target(result, pool, metric):
    assert_target(result, pool, metric)
