"""Shared by the three-source accuracy scenarios (test_stand_accuracy_*.py): the quick cases
of sylva.evaluation.three_sources for some pools, run through ``sylva map`` and ``sylva
detect --mode stand`` as a user runs them, and one test per pool and target.

Targets the pipeline does not meet are marked xfail(strict=True, raises=AssertionError):
the suite stays green while they fail, any other error (the harness breaking) still fails,
and the day a fix makes one pass the test turns into a failure (XPASS strict) -- then delete
its line from EXPECTED_FAILURES of the test file, in the change that fixes it.
"""
import os

import pytest

from sylva.evaluation import three_sources
from sylva.evaluation.real_mapping import real_data_dir


def evaluate_pools(pools, work_dir, need_real=False):
    data = real_data_dir()
    if need_real and data is None:
        pytest.skip("real data absent: set SYLVA_REAL_DATA_DIR to ../shared/data/real")
    cases = [c for c in three_sources.case_list(True, data) if c.pool in pools]
    records = [three_sources.evaluate_case(c, os.path.join(work_dir, c.name.replace("/", "_").replace("@", "_")))
               for c in cases]
    return {"records": records, "pooled": three_sources.pool_records(records)}


def target_params(pools, expected_failures):
    """(pool, metric) parameters with a strict xfail mark on the expected failures."""
    out = []
    for pool in pools:
        for metric in three_sources.TARGETS[pool]:
            reason = expected_failures.get((pool, metric))
            marks = [pytest.mark.xfail(strict=True, raises=AssertionError, reason=reason)] if reason else []
            out.append(pytest.param(pool, metric, marks=marks, id="{}-{}".format(pool, metric)))
    return out


def assert_target(result, pool, metric):
    p = result["pooled"][pool]
    check = next(c for c in p["checks"] if c["metric"] == metric)
    per_case = {r["name"]: next((c["value"] for c in r.get("checks", []) if c["metric"] == metric), None)
                for r in result["records"] if r["pool"] == pool}
    assert check["pass"], "{}: {} = {} (target {}); per case {}".format(pool, metric, check["value"],
                                                                     check["target"], per_case)


def assert_cases_scored(result, pools, min_true_stems=1, min_ground_cells=1):
    """The harness itself: every case of the pools ran and has something to score."""
    for r in result["records"]:
        if r["pool"] not in pools:
            continue
        assert r["status"] == "ok", r
        f = r["figures"]
        if "true_stems" in f:
            assert f["true_stems"] >= min_true_stems, (r["name"], f["true_stems"])
        if "ground_cells_scored" in f:
            assert f["ground_cells_scored"] >= min_ground_cells, (r["name"], f["ground_cells_scored"])


def pool_tests(pools, expected_failures, min_true_stems=1, min_ground_cells=1, need_real=False, harness_pools=None):
    """The fixture and tests of a scenario file over `pools`; assign them to module names:
    result, test_every_case_ran_and_has_truth_to_score, test_target = pool_tests(...)."""
    @pytest.fixture(scope="module")
    def result(tmp_path_factory):
        return evaluate_pools(pools, str(tmp_path_factory.mktemp("cases")), need_real)

    def test_every_case_ran_and_has_truth_to_score(result):
        assert_cases_scored(result, harness_pools or pools, min_true_stems, min_ground_cells)

    @pytest.mark.parametrize("pool,metric", target_params(pools, expected_failures))
    def test_target(result, pool, metric):
        assert_target(result, pool, metric)

    return result, test_every_case_ran_and_has_truth_to_score, test_target
