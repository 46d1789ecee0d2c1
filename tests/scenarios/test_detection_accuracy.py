"""Scenario: tree detection accuracy on a small seeded simulated stand (the detection targets).

A 20 x 20 m stand with medium clutter, mapped by the simulated handheld walk; the local
detector on 6 x 6 m patches and the stand mode on the whole plot, scored against the
simulator's ground truth by sylva.evaluation.detection.
"""
import sys

import pytest

from sylva.evaluation import detection


@pytest.fixture(scope="module")
def result():
    return detection.evaluate([(0.1, "medium")], patches_per_stand=8, size_m=20.0, seed=3, log=sys.stderr)


def test_patch_recall_and_precision(result):
    p = result["patches"]
    assert p["true_positives"] > 5, p
    assert p["recall"] >= detection.TARGETS["patch_recall"], p
    assert p["precision"] >= detection.TARGETS["patch_precision"], p


def test_patch_position_and_dbh(result):
    p = result["patches"]
    assert p["position_error_m"] <= detection.TARGETS["position_error_m"], p
    assert p["dbh_count"] > 3, p
    assert p["dbh_rmse_m"] <= detection.TARGETS["dbh_rmse_m"], p


def test_plot_recall_and_precision(result):
    q = result["plot"]
    assert q["recall"] >= detection.TARGETS["plot_recall"], q
    assert q["precision"] >= detection.TARGETS["plot_precision"], q
