"""Scenario: drive one short path with a cusp on the MuJoCo machine (CI).

Forward 12 m with a bend, stop, wait, reverse 8 m turning: the controller must reach the
goal, stop once at the cusp and stay within the simulation tracking target."""
import json
import math
import subprocess
import sys
import os

import numpy as np

from sylva import control
from sylva.evaluation import tracking


def test_drive_path_with_one_cusp(tmp_path):
    segs = tracking.build_path([(1, 6.0, 0.0), (1, 6.0, 1.0 / 12.0), (-1, 8.0, -1.0 / 12.0)])
    path = tracking.to_tracking_path(segs)
    assert path.cusp_count() == 1
    res = control.simulate_drive(path)
    assert res["status"] == "goal_reached", res["status"]
    assert res["cusps_done"] == 1
    assert res["mean_error_m"] < 0.10
    assert res["max_error_m"] < 0.40
    assert res["final_position_error_m"] < 0.30
    assert abs(res["distance_forward_m"] - 12.0) < 1.0
    assert abs(res["distance_backward_m"] - 8.0) < 1.0
    # Speed reverses sign after the cusp.
    traj = res["trajectory"]
    assert traj[:, 4].max() > 0.3 and traj[:, 4].min() < -0.3

    # The same through the CLI implementation (sylva sim drive): JSON + exit code 0.
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps({"segments": [{"direction": int(d), "poses": p.tolist()} for d, p in segs]}))
    from sylva import simdrive
    import argparse

    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    simdrive.add_drive_parser(sub)
    out = tmp_path / "drive.json"
    args = parser.parse_args(["drive", "--path", str(plan), "--out", str(out)])
    assert args.func(args) == 0
    data = json.loads(out.read_text())
    assert data["status"] == "goal_reached"
    assert len(data["trajectory"]["rows"]) > 10
