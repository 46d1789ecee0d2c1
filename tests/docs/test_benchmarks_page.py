"""docs/benchmarks.md is the page scripts/render_benchmarks.py makes from the records in
docs/benchmarks/*.json (format: docs/benchmarks/README.md): regenerating it gives the same
bytes, and every record is complete."""
import json
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
import render_benchmarks as rb  # noqa: E402


def test_page_regenerates_byte_identical_from_the_records():
    page = (ROOT / "docs" / "benchmarks.md").read_text(encoding="utf-8")
    assert rb.render(rb.load_all()) == page, "docs/benchmarks.md differs from docs/benchmarks/*.json: " \
                                             "run scripts/render_benchmarks.py"


def test_every_record_says_what_ran_where():
    records = sorted((ROOT / "docs" / "benchmarks").glob("*.json"))
    assert records
    for path in records:
        r = json.loads(path.read_text(encoding="utf-8"))
        assert r["command"].strip() and r["title"].strip(), path.name
        assert len(r["commit"]) >= 7, path.name
        m = r["machine"]
        assert m.get("cpu") and m.get("cores"), path.name
        assert len(m["load_average"]["start"]) == 3 and len(m["load_average"]["end"]) == 3, path.name


def refused(folder, record, *words):
    """load_all refuses `record` (as bad.json in `folder`) with a RecordError naming `words`."""
    (folder / "bad.json").write_text(json.dumps(record))
    with pytest.raises(rb.RecordError) as exc:
        rb.load_all(folder)
    for word in ("bad.json",) + words:
        assert word in str(exc.value)


def small_record(**changes):
    record = {"title": "t", "command": "c", "commit": "abcdef0", "machine": {"cpu": "x", "cores": 2},
              "result": {"targets": {"recall": ">= 0.93", "bad": "at least 0.9"}, "recall": 0.92,
                         "runs": [{"rmse_m": 0.1}, {"rmse_m": 0.2}]},
              "figures": [{"name": "recall", "path": "recall", "target": {"path": "targets.recall"}}]}
    record.update(changes)
    return record


def test_a_bad_record_is_refused_with_its_name(tmp_path):
    refused(tmp_path, small_record(figures=[{"name": "x", "path": "runs.*.no_such_key", "agg": "max"}]),
            "no_such_key")
    refused(tmp_path, small_record(figures=[{"name": "x", "path": "runs.*.rmse_m"}]), "agg")
    refused(tmp_path, small_record(figures=[]), "no figures")


def test_targets_the_result_states_as_text(tmp_path):
    """Evaluations that report a target as text (">= 0.93") are judged by it; text that is not
    an operator and a number is refused."""
    (tmp_path / "t.json").write_text(json.dumps(small_record()))
    [(_, (_, rows))] = rb.load_all(tmp_path)
    fig, value, op, goal, passed = rows[0]
    assert (value, op, goal, passed) == (0.92, ">=", 0.93, False)
    (tmp_path / "t.json").unlink()
    refused(tmp_path, small_record(figures=[{"name": "r", "path": "recall", "target": {"path": "targets.bad"}}]),
            "at least 0.9")


def test_a_run_made_elsewhere_is_recorded_with_its_commit_and_load(tmp_path):
    import record_benchmark
    source = json.loads((ROOT / "docs" / "benchmarks" / "laz.json").read_text(encoding="utf-8"))
    (tmp_path / "out.json").write_text(json.dumps(source["result"]))
    record = {k: source[k] for k in ("title", "order", "description", "command", "form", "figures")}
    path = tmp_path / "laz.json"
    path.write_text(json.dumps(record))
    assert record_benchmark.main([str(path), "--result", str(tmp_path / "out.json"), "--commit", "abc1234",
                                  "--load-average", "1,2,3", "4,5,6", "--no-render"]) == 0
    r = json.loads(path.read_text(encoding="utf-8"))
    assert r["result"] == source["result"] and r["commit"] == "abc1234"
    assert r["machine"]["load_average"] == {"start": [1, 2, 3], "end": [4, 5, 6]} and r["machine"]["cores"]
    with pytest.raises(SystemExit, match="1,2"):
        record_benchmark.main([str(path), "--result", str(tmp_path / "out.json"), "--commit", "abc1234",
                               "--load-average", "1,2", "4,5,6", "--no-render"])
