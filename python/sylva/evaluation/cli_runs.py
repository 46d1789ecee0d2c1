"""Run ``sylva map`` and ``sylva detect --mode stand`` exactly as a user does, for the
evaluations: the verbs are parsed and run by the CLI's own parser and command functions
(sylva.cli.build_parser), on a cloud file, with no parameter set by the evaluation except
the ones a user passes on the command line (the cell size of airborne files). Whatever the
CLI chooses from the data (its cloud profile and defaults) is what gets scored; the choices
are read back from the outputs (summary.json, the detections CSV) and reported beside the
figures.
"""
import contextlib
import csv
import io
import json
import os
import time

import numpy as np


def _run_verb(argv):
    """Parses and runs one verb of the sylva CLI in this process; returns (seconds, stderr).
    Errors propagate (ValueError / OSError), with the verb's terminal output in the message."""
    from .. import cli

    args = cli.build_parser().parse_args(argv)
    err = io.StringIO()
    t0 = time.monotonic()
    try:
        with contextlib.redirect_stderr(err):
            code = args.func(args)
    except (ValueError, OSError) as exc:
        raise type(exc)("sylva {} failed: {}\n{}".format(" ".join(argv), exc, err.getvalue().strip()))
    if code not in (0, None):
        raise RuntimeError("sylva {} exited with {}:\n{}".format(" ".join(argv), code, err.getvalue().strip()))
    return time.monotonic() - t0, err.getvalue()


def run_map(cloud_path, out_dir, resolution_m=None):
    """``sylva map CLOUD -o OUT_DIR [--resolution R]``; returns (GridMap, summary dict, seconds, terminal text)."""
    from .. import mapping

    argv = ["map", cloud_path, "-o", out_dir, "--quiet"]
    if resolution_m is not None:
        argv += ["--resolution", repr(float(resolution_m))]
    seconds, text = _run_verb(argv)
    with open(os.path.join(out_dir, "summary.json")) as f:
        summary = json.load(f)
    return mapping.load_map(os.path.join(out_dir, "map.sylvamap")), summary, seconds, text


def run_stand_detection(cloud_path, out_dir):
    """``sylva detect CLOUD -o OUT_DIR/trees.csv --mode stand``; returns (detections dict of
    arrays x, y, z, dbh_m, score, source; seconds; terminal text); see read_detections_csv."""
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, "trees.csv")
    seconds, text = _run_verb(["detect", cloud_path, "-o", path, "--mode", "stand"])
    return read_detections_csv(path), seconds, text


def read_detections_csv(path):
    """The CSV of `sylva detect`; x, y are the breast-height centre when the CSV carries it
    (columns breast_height_x, breast_height_y), else the CSV's x, y; snag (bool) from the
    class column (False without one). ValueError naming the file and line for a class other
    than tree or snag."""
    cols = {"x": [], "y": [], "z": [], "dbh_m": [], "score": [], "source": [], "snag": []}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row.get("breast_height_x") not in (None, "") and row.get("breast_height_y") not in (None, ""):
                row = dict(row, x=row["breast_height_x"], y=row["breast_height_y"])
            for k in ("x", "y", "z", "dbh_m", "score"):
                v = row.get(k, "")
                cols[k].append(float(v) if v not in ("", None) else np.nan)
            cols["source"].append(row.get("source", ""))
            cls = (row.get("class") or "tree").strip().lower()
            if cls not in ("tree", "snag"):
                raise ValueError("{} line {}: class must be tree or snag, got {!r}".format(
                    path, len(cols["snag"]) + 2, row.get("class")))
            cols["snag"].append(cls == "snag")
    out = {k: np.asarray(v, dtype=np.float64) for k, v in cols.items() if k not in ("source", "snag")}
    out["source"] = np.asarray(cols["source"], dtype=object)
    out["snag"] = np.asarray(cols["snag"], dtype=bool)
    return out
