"""Mapping and stand detection scored on three sources (sylva::sim, the independent stand
model sylva.standgen, the real files), through the CLI's own path (cli_runs), with the
targets beside the figures. Used by ``sylva eval mapping``, ``sylva eval stand-detection``,
``sylva eval real-mapping`` and the scenario tests; docs/evaluations.md describes the JSON.

Cases are grouped in pools; each pool has its targets, judged on the pooled figures (counts
summed over its cases, RMSEs over all their cells / stems) and reported per case too.
"""
import os
import shutil
import sys
import tempfile
import time


from . import cases as C
from . import scoring

SCHEMA_VERSION = 1

# The snag mark: a live tree marked a snag is skipped as a harvest target (the mission's and
# sylva plan's selection), so at most 2 % of the live trees matched may carry it in any pool.
_SNAG_MARK = {"live_marked_snag_fraction": ("<=", 0.02)}
_SYNTHETIC = {
    "recall": (">=", 0.93), "precision": (">=", 0.97), "dbh_rmse_m": ("<=", 0.03),
    "ground_inlier_rmse_m": ("<=", 0.05), "ground_outlier_fraction": ("<=", 0.01),
    "trunk_obstacle_fraction": (">=", 1.0), "open_ground_free_fraction": (">=", 0.98), **_SNAG_MARK,
}
_REAL = {"recall": (">=", 0.90), "precision": (">=", 0.95), "dbh_rmse_m": ("<=", 0.03),
         "trunk_obstacle_fraction": (">=", 1.0), **_SNAG_MARK}
#: Targets per pool, the accuracy that mapping and stand detection must show (synthetic stands at
#: 0.1 m cells, the same on 30 % slopes, the real labelled plots pooled, airborne files at 0.5-1 m
#: cells; the mission's own stands, the clouds the demo detects its targets in: the snag mark).
TARGETS = {
    "sim": _SYNTHETIC, "sim_slope30": _SYNTHETIC, "standgen": _SYNTHETIC, "standgen_slope30": _SYNTHETIC,
    "real": _REAL, "real_steep": _REAL, "real_normalised": _REAL,
    "als": {"ground_rmse_m": ("<=", 0.30), "reference_points_covered_fraction": (">=", 0.90)},
    "sim_mission": dict(_SNAG_MARK),
}
#: Floors judged on a pool's pooled figures in the full form only, not per case nor in the quick
#: form: the share of the stand model's snags the snag mark finds says something only over many
#: snags (the full form's standgen pools hold 73 and 32, the quick form's 2 and 4, a case 0-20).
#: The mark needs evidence (a top seen to its end, nothing of its own over it) that tops in or
#: just under neighbouring crowns and tops thinned out by occlusion lack: a fifth, not all.
FULL_FORM_POOL_TARGETS = {"standgen": {"snags_marked_fraction": (">=", 0.2)},
                          "standgen_slope30": {"snags_marked_fraction": (">=", 0.2)}}
DETECTION_METRICS = ("recall", "precision", "dbh_rmse_m", "live_marked_snag_fraction", "snags_marked_fraction")
POOL_SOURCE = {"sim": "sim", "sim_slope30": "sim", "standgen": "standgen", "standgen_slope30": "standgen",
               "real": "real", "real_steep": "real", "real_normalised": "real", "als": "real",
               "sim_mission": "sim"}
#: The mission's stands (full form): the layouts and densities of ``sylva eval mission``'s matrix,
#: 40 m, medium clutter, scanned by the demo's mapping walk (layout, trees per m^2, seed).
MISSION_STANDS = (("alley", 0.14, 1), ("alley", 0.2, 3), ("uniform", 0.05, 3), ("uniform", 0.1, 2),
                  ("unstructured", 0.1, 4), ("unstructured", 0.2, 2))


def case_list(quick, data_dir):
    """The cases of the quick form (CI-sized) or the full form."""
    out = []
    if quick:
        out += [C.sim_case("sim/alley-30m-s1", "sim", 1, 30.0),
                C.sim_case("sim/slope30-24m-s2", "sim_slope30", 2, 24.0, slope_percent=30.0),
                C.standgen_case("standgen/mls-40m-s1", "standgen", 1, 40.0),
                C.standgen_case("standgen/tls-20m-s3", "standgen", 3, 20.0, sensor_preset="tls"),
                C.standgen_case("standgen/normalised-30m-s4", "standgen", 4, 30.0, heights="normalised"),
                C.standgen_case("standgen/slope30-30m-s2", "standgen_slope30", 2, 30.0, terrain_slope_percent=30.0)]
    else:
        out += [C.sim_case("sim/alley-40m-s{}".format(s), "sim", s, 40.0) for s in (1, 2, 3)]
        out += [C.sim_case("sim/unstructured-40m-s4", "sim", 4, 40.0, layout="unstructured"),
                C.sim_case("sim/uniform-high-40m-s5", "sim", 5, 40.0, layout="uniform", clutter="high")]
        out += [C.sim_case("sim/slope30-30m-s{}".format(s), "sim_slope30", s, 30.0, slope_percent=30.0)
                for s in (6, 7)]
        out += [C.standgen_case("standgen/mls-60m-s{}".format(s), "standgen", s, 60.0) for s in (1, 2, 3)]
        out += [C.standgen_case("standgen/tls-30m-s4", "standgen", 4, 30.0, sensor_preset="tls"),
                C.standgen_case("standgen/normalised-60m-s5", "standgen", 5, 60.0, heights="normalised"),
                C.standgen_case("standgen/dense-60m-s6", "standgen", 6, 60.0, trees_per_ha=1400.0)]
        out += [C.standgen_case("standgen/slope30-60m-s{}".format(s), "standgen_slope30", s, 60.0,
                                terrain_slope_percent=30.0) for s in (7, 8)]
        out += [C.standgen_case("standgen/slope45-40m-s9", "standgen_slope30", 9, 40.0, terrain_slope_percent=45.0)]
        out += [C.sim_case("sim_mission/{}-{}-s{}".format(layout, density, seed), "sim_mission", seed, 40.0,
                           density=density, layout=layout) for layout, density, seed in MISSION_STANDS]
    if data_dir:
        out += [C.real_plot_case("real/" + p, "real", data_dir, p) for p in C.REAL_PLOTS]
        steep = ("spanner_mls_sparse",) if quick else C.REAL_PLOTS
        normalised = ("treels_pine_plot",) if quick else C.REAL_PLOTS
        out += [C.real_plot_case("real_steep/" + p, "real_steep", data_dir, p, "steep") for p in steep]
        out += [C.real_plot_case("real_normalised/" + p, "real_normalised", data_dir, p, "normalised")
                for p in normalised]
        als = C.ALS_FILES[:2] if quick else C.ALS_FILES
        resolutions = (1.0,) if quick else (0.5, 1.0)
        out += [C.als_case("als/{}@{}m".format(os.path.splitext(os.path.basename(f))[0], r), "als", data_dir, f, r)
                for f in als for r in resolutions]
    return out


def _check(value, rule):
    op, target = rule
    if value is None:
        return False
    return value >= target - 1e-12 if op == ">=" else value <= target + 1e-12


def checks(figures, targets, metrics=None):
    """[{metric, value, target, pass}] for the targets whose metric is among `metrics`."""
    out = []
    for m, rule in targets.items():
        if metrics is not None and m not in metrics:
            continue
        v = figures.get(m)
        out.append({"metric": m, "value": v, "target": "{} {}".format(*rule), "pass": _check(v, rule)})
    return out


def evaluate_case(case, work_dir, mapping=True, detection=True, log=sys.stderr):
    """Builds the case, runs ``sylva map`` and/or ``sylva detect --mode stand`` on its cloud
    and scores them; returns the case record (see docs/evaluations.md)."""
    rec = {"name": case.name, "pool": case.pool, "source": POOL_SOURCE[case.pool], "description": case.description,
           "status": "ok"}
    t0 = time.monotonic()
    try:
        cloud, truth, info = case.build(os.path.join(work_dir, "input"))
    except (OSError, ValueError) as exc:
        rec.update(status="unavailable", reason=str(exc))
        print("  {}: unavailable: {}".format(case.name, exc), file=log, flush=True)
        return rec
    rec["input"] = info
    rec["seconds"] = {"build": round(time.monotonic() - t0, 2)}
    figures = {}
    try:
        _run_verbs(case, cloud, truth, work_dir, mapping, detection, rec, figures)
    except (OSError, ValueError, RuntimeError) as exc:
        # A verb that refuses a cloud is a result too: the case fails, the others still run.
        rec.update(status="error", reason=str(exc))
        print("  {}: error: {}".format(case.name, exc), file=log, flush=True)
    rec["figures"] = figures
    metrics = _metrics(mapping, detection)
    rec["checks"] = checks(figures, TARGETS[case.pool], metrics)
    rec["pass"] = all(c["pass"] for c in rec["checks"])
    return rec


def _run_verbs(case, cloud, truth, work_dir, mapping, detection, rec, figures):
    from . import cli_runs

    if mapping:
        grid, summary, secs, _ = cli_runs.run_map(cloud, os.path.join(work_dir, "map"), case.resolution_m)
        rec["seconds"]["map"] = round(secs, 2)
        rec["map"] = {"resolution_m": summary["map"]["resolution_m"], "cells": summary["cells"],
                      "parameters_yaml": summary.get("parameters")}
        for k in ("profile", "setup", "warnings"):  # what sylva map chose from the cloud
            if k in summary:
                rec["map"][k] = summary[k]
        if truth.terrain is not None:
            figures.update(scoring.score_ground_function(grid, truth))
        elif truth.reference_ground is not None:
            figures.update(scoring.score_ground_points(grid, truth.reference_ground, truth.stems))
        if truth.stems is not None:
            figures.update(scoring.score_trunks(grid, truth.stems))
    if detection and truth.stems is not None:
        det, secs, text = cli_runs.run_stand_detection(cloud, os.path.join(work_dir, "detect"))
        rec["seconds"]["detect"] = round(secs, 2)
        rec["detect"] = {"terminal": text.strip().splitlines()[-1] if text.strip() else ""}
        figures.update(scoring.score_detection(det, truth.stems, truth.detection_area))


def pool_targets(pool, full_form=False):
    """The targets a pool's pooled figures are judged on: TARGETS[pool], plus
    FULL_FORM_POOL_TARGETS[pool] in the full form."""
    return {**TARGETS[pool], **(FULL_FORM_POOL_TARGETS.get(pool, {}) if full_form else {})}


def _metrics(mapping, detection):
    keys = set()
    for t in list(TARGETS.values()) + list(FULL_FORM_POOL_TARGETS.values()):
        keys |= set(t)
    return {k for k in keys if (k in DETECTION_METRICS and detection) or (k not in DETECTION_METRICS and mapping)}


def pool_records(records, mapping=True, detection=True, full_form=False):
    """Pooled figures and checks per pool (on pool_targets(pool, full_form))."""
    metrics = _metrics(mapping, detection)
    out = {}
    for pool in TARGETS:
        rows = [r for r in records if r["pool"] == pool]
        if not rows:
            continue
        ok = [r for r in rows if r["status"] == "ok"]
        fig = {}
        if mapping:
            fig.update(scoring.pool_map([r["figures"] for r in ok]))
        if detection and any("true_stems" in r["figures"] for r in ok):
            fig.update(scoring.pool_detection([r["figures"] for r in ok if "true_stems" in r["figures"]]))
        ch = checks(fig, pool_targets(pool, full_form), metrics)
        unavailable = [r["name"] for r in rows if r["status"] != "ok"]
        out[pool] = {"cases": [r["name"] for r in rows], "unavailable": unavailable, "figures": fig, "checks": ch,
                     "pass": bool(ch) and all(c["pass"] for c in ch) and not unavailable}
    return out


def run(what, quick, data_dir=None, work_dir=None, pools=None, keep=False, log=sys.stderr):
    """Evaluates the cases (mapping and/or detection, `what`), pools them and returns the
    result dict. pools: restrict to these pool names. keep: keep the written clouds and maps."""
    mapping, detection = "mapping" in what, "detection" in what
    metrics = _metrics(mapping, detection)
    # Without a choice of pools, a pool with no target among the parts evaluated is left out
    # (the mission's stands have only a detection target).
    cases = [c for c in case_list(quick, data_dir)
             if (c.pool in pools if pools is not None else any(m in metrics for m in TARGETS[c.pool]))]
    if data_dir is None:
        print("sylva eval: the real data folder was not found (pass --data or set SYLVA_REAL_DATA_DIR); "
              "the real and airborne cases are left out", file=log, flush=True)
    base = work_dir or tempfile.mkdtemp(prefix="sylva-eval-")
    records = []
    try:
        for case in cases:
            print("sylva eval: {} ({})".format(case.name, case.description), file=log, flush=True)
            d = os.path.join(base, case.name.replace("/", "_").replace("@", "_"))
            rec = evaluate_case(case, d, mapping, detection, log)
            records.append(rec)
            if not keep:
                shutil.rmtree(d, ignore_errors=True)
            print("  " + _line(rec), file=log, flush=True)
    finally:
        if not keep and work_dir is None:
            shutil.rmtree(base, ignore_errors=True)
    pooled = pool_records(records, mapping, detection, full_form=not quick)
    for r in records:
        for k in ("_dbh_errors", "_position_errors"):
            r.get("figures", {}).pop(k, None)
    return {"schema_version": SCHEMA_VERSION, "evaluation": "+".join(sorted(what)), "quick": bool(quick),
            "data_dir": data_dir,
            "targets": {p: {m: "{} {}".format(*r) for m, r in pool_targets(p, not quick).items()} for p in TARGETS},
            "cases": records, "pooled": pooled, "pass": all(p["pass"] for p in pooled.values())}


def _line(rec):
    if rec["status"] != "ok":
        return "{}: {}".format(rec["status"], rec.get("reason", ""))
    parts = []
    for c in rec["checks"]:
        v = c["value"]
        parts.append("{} {} ({} {})".format(c["metric"], "-" if v is None else "{:.3f}".format(v), c["target"],
                                            "ok" if c["pass"] else "FAIL"))
    return "; ".join(parts)


def _fmt(v):
    return "-" if v is None else "{:.3f}".format(v)


def markdown(result):
    """Per pool: the pooled figures with their targets, then one row per case."""
    lines = []
    for pool, p in result["pooled"].items():
        lines.append("### {} ({})".format(pool, "pass" if p["pass"] else "FAIL"))
        lines.append("")
        metrics = [c["metric"] for c in p["checks"]]
        lines.append("| case | " + " | ".join(metrics) + " |")
        lines.append("|---" * (len(metrics) + 1) + "|")
        lines.append("| **target** | " + " | ".join(c["target"] for c in p["checks"]) + " |")
        lines.append("| **pooled** | " + " | ".join("{} {}".format(_fmt(c["value"]), "ok" if c["pass"] else "FAIL")
                                                   for c in p["checks"]) + " |")
        for r in result["cases"]:
            if r["pool"] != pool:
                continue
            if r["status"] != "ok":
                lines.append("| {} | {} |".format(r["name"], "unavailable: " + r.get("reason", "").split(":")[-1].strip()))
                continue
            by = {c["metric"]: c for c in r["checks"]}
            lines.append("| {} | ".format(r["name"]) + " | ".join(
                _fmt(by[m]["value"]) if m in by else "-" for m in metrics) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def emit(result, json_path):
    """Writes `result` (what run() returns) to `json_path` with its markdown() table beside it
    as .md (None: write nothing), prints the table to stderr and the JSON to stdout; returns
    `result` (sylva.evaluation.emit_result)."""
    from . import emit_result

    return emit_result(result, json_path, markdown(result))


def add_arguments(p):
    """Adds the options every three-source sub-verb takes to the argparse parser `p`: --json,
    --quick, --data, --pools and --work-dir."""
    p.add_argument("--json", help="write the figures to this file (and a .md table beside it)")
    p.add_argument("--quick", action="store_true", help="CI-sized cases (one or two per pool)")
    p.add_argument("--data", help="folder with the real scans (default ../shared/data/real or SYLVA_REAL_DATA_DIR)")
    p.add_argument("--pools", help="comma-separated pools to run (default all): " + ", ".join(TARGETS))
    p.add_argument("--work-dir", help="keep the generated clouds, maps and detections here")


def run_from_args(args, what, default_pools=None):
    """Runs the evaluation a sub-verb's parsed `args` ask for (the options of add_arguments()):
    `what` names the parts ("mapping", "detection" or both), `default_pools` the pools run
    without --pools (None: all). Returns the result after emit(). OSError when --data is not
    a folder, ValueError for an unknown pool."""
    from .real_mapping import real_data_dir

    data = args.data or real_data_dir()
    if args.data and not os.path.isdir(args.data):
        raise OSError("--data {}: no such folder".format(args.data))
    pools = args.pools.split(",") if args.pools else default_pools
    if pools:
        unknown = set(pools) - set(TARGETS)
        if unknown:
            raise ValueError("--pools: unknown pool(s) {} (known: {})".format(", ".join(sorted(unknown)),
                                                                             ", ".join(TARGETS)))
    result = run(what, args.quick, data, args.work_dir, pools, keep=bool(args.work_dir))
    return emit(result, args.json)
