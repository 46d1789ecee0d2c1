"""docs/benchmarks.md is the page scripts/render_benchmarks.py makes from the records in
docs/benchmarks/*.json (format: docs/benchmarks/README.md): regenerating it gives the same
bytes, and every record is complete."""
import json
import pathlib
import sys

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


def test_a_bad_record_is_refused_with_its_name(tmp_path):
    good = json.loads((ROOT / "docs" / "benchmarks" / "mapping.json").read_text(encoding="utf-8"))
    bad = dict(good, figures=[{"name": "x", "path": "runs.*.no_such_key", "agg": "max"}])
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    try:
        rb.load_all(tmp_path)
    except rb.RecordError as exc:
        assert "bad.json" in str(exc) and "no_such_key" in str(exc)
    else:
        raise AssertionError("a figure path that is not in the result was accepted")
    list_without_agg = dict(good, figures=[{"name": "x", "path": "runs.*.ground_rmse_m"}])
    (tmp_path / "bad.json").write_text(json.dumps(list_without_agg))
    try:
        rb.load_all(tmp_path)
    except rb.RecordError as exc:
        assert "agg" in str(exc)
    else:
        raise AssertionError("a list-valued figure without an aggregate was accepted")
