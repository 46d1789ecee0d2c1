"""Scenario: the reduced mission with the MuJoCo machine behind the HEAP CAN protocol
(`sylva demo --can`): every command and state crosses the DBC-encoded virtual bus, the bus is
recorded in candump format and python-can reads the recording back."""
import json
import subprocess
import sys

import can  # python3-can: a declared dependency (scripts/debian-packages.txt)


def test_mission_over_the_can_bus_is_recorded(tmp_path):
    out = tmp_path / "demo"
    cmd = [sys.executable, "-m", "sylva", "demo", "-o", str(out), "--trees", "2", "--size", "30",
           "--resolution", "0.2", "--clutter", "low", "--seed", "3", "--can"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "through the HEAP CAN bus" in p.stderr
    s = json.loads((out / "summary.json").read_text())
    c = s["can"]
    # The protocol itself stayed healthy for the whole mission.
    assert c["safe_stops"] == 0 and c["checksum_errors"] == 0 and c["frames_lost"] == 0
    assert c["commands_sent"] > 10000 and c["frames_received"] > 10000
    # The mission drove, scanned and grabbed through the bus, as it does without it.
    tasks = {json.loads(l)["task"] for l in (out / "mission_log.jsonl").read_text().splitlines()}
    assert {"plan_approach", "follow_path", "scan_tree", "grab_tree"} <= tasks
    assert s["localization"]["status"] == "ok"
    grabbed = [t for t in s["trees"] if t["status"] == "grabbed"]
    assert len(grabbed) == 2, [(t["id"], t["status"], t.get("reason")) for t in s["trees"]]
    # Measured 2026-12-13: 0.052 and 0.003 m from the true axes (the bound is the 0.1 m).
    assert all(t["grasp_error_m"] < 0.1 for t in grabbed), [t["grasp_error_m"] for t in grabbed]
    # The recording opens in python-can with every frame.
    frames = list(can.LogReader(str(out / "can_bus.log")))
    assert len(frames) == c["frames_recorded"]
    assert {f.arbitration_id for f in frames} >= {0x100, 0x200, 0x203}  # leg state, steering and arm commands
