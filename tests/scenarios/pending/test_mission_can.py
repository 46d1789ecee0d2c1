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
    # The mission drove, scanned and reached the arm through the bus (what the arm then did is
    # the mission's business; see docs/benchmarks.md for the outcomes).
    tasks = {json.loads(l)["task"] for l in (out / "mission_log.jsonl").read_text().splitlines()}
    assert {"plan_approach", "follow_path", "scan_tree", "grab_tree"} <= tasks
    # The recording opens in python-can with every frame.
    frames = list(can.LogReader(str(out / "can_bus.log")))
    assert len(frames) == c["frames_recorded"]
    assert {f.arbitration_id for f in frames} >= {0x100, 0x200, 0x203}  # leg state, steering and arm commands
