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
    # The grasp target: within 0.1 m of the true axes (this stand: about 0.05 and 0.003 m).
    assert all(t["grasp_error_m"] < 0.1 for t in grabbed), [t["grasp_error_m"] for t in grabbed]
    # The recording opens in python-can with every frame.
    frames = list(can.LogReader(str(out / "can_bus.log")))
    assert len(frames) == c["frames_recorded"]
    assert {f.arbitration_id for f in frames} >= {0x100, 0x200, 0x203}  # leg state, steering and arm commands


def _can_mission(tmp_path):
    """HarvestMission on the MuJoCo machine behind the CAN bridge in a flat, nearly empty
    stand, driving towards its one tree."""
    import numpy as np
    from sylva import hardware, machine as machine_mod, mission, sim

    c = sim.ForestConfig()
    c.size_x_m = c.size_y_m = 30.0
    c.layout, c.clearing_size_m, c.density_trees_per_m2, c.seed = "unstructured", 12.0, 0.01, 1
    c.apply_clutter_level("none")
    c.terrain.slope_deg = c.terrain.bump_amplitude_m = c.terrain.roughness_amplitude_m = 0.0
    c.terrain.ditch_count = 0
    w = sim.ForestWorld.generate(c)
    grid = w.ground_truth_map(0.2)
    grid.set("occupancy", grid["obstacle"].copy())
    tree = min(w.trees, key=lambda t: np.hypot(*(np.asarray(t.position) - [15.9, 7.8])))
    mc = sim.SimulatedMachineConfig()
    mc.start_x_m, mc.start_y_m, mc.terrain_size_m = 15.0, 16.0, 40.0
    mc.trunk_obstacles = False
    plant = sim.SimulatedMachine(mc, w)
    bcfg = hardware.CanBridgeConfig()
    bcfg.machine.limits = hardware.HeapCanLimits.from_kinematics(machine_mod.HeapKinematicsConfig.heap_default())
    bridge = hardware.CanBridgedMachine(plant, bcfg)
    cfg = mission.HarvestMissionConfig()
    cfg.planner.time_budget_s, cfg.planner.seed = 1.0, 7
    cfg.log_path = str(tmp_path / "mission_log.jsonl")
    h = mission.HarvestMission(bridge, grid, [mission.TargetTree("t", *tree.position)], cfg)
    while not any(e.task == "follow_path" and e.event == "started" for e in h.events()):
        h.step_task()
    h.run(3.0)
    assert abs(plant.state()["forward_speed_mps"]) > 0.2
    return h, plant, bridge, mission


def test_mission_released_over_the_can_bus_drives_on(tmp_path):
    """The CAN machine goes on reporting the operator stop for about 1 s after the release
    (recovery_hold_s and the bus round trip): the mission released by its operator waits
    that out instead of stopping again, and drives on; a stop pressed on the machine after
    that still stops it."""
    h, plant, bridge, mission = _can_mission(tmp_path)
    stops = lambda: [e.detail for e in h.events() if e.event == "operator_stop"]  # noqa: E731
    h.operator_stop(True)
    for _ in range(200):
        h.tick()
    assert abs(plant.state()["forward_speed_mps"]) < 0.05
    h.operator_stop(False)
    assert bridge.state()["faults"] & (1 << 5)  # machine::kFaultOperatorStop, still held by the bus
    speeds = []
    for _ in range(10):
        h.run(0.5)
        speeds.append(abs(plant.state()["forward_speed_mps"]))
    assert h.status == mission.MissionStatus.RUNNING and not h.operator_stop_engaged, stops()
    assert stops() == ["engaged", "released"]
    assert max(speeds) > 0.2, speeds  # driving on to the tree
    # Re-armed before the first task: no task saw the machine outside the autonomous mode.
    assert not [e.detail for e in h.events() if e.event == "failed"]
    # The machine's own stop button, pressed after the release: a new stop.
    bridge.set_controller_operator_stop(True)
    h.run(1.0)
    assert h.status == mission.MissionStatus.STOPPED and h.operator_stop_engaged
    assert stops() == ["engaged", "released", "engaged"]


def test_a_stop_the_machine_keeps_after_the_release_stops_the_mission(tmp_path):
    """The machine's stop button pressed as the operator releases the mission and kept: the
    report outlasts release_hold_max_s and the mission takes it for a stop again."""
    h, plant, bridge, mission = _can_mission(tmp_path)
    h.operator_stop(True)
    for _ in range(100):
        h.tick()
    h.operator_stop(False)
    bridge.set_controller_operator_stop(True)
    t0 = plant.state()["time_s"]
    h.run(h.config.release_hold_max_s + 1.0)
    assert h.status == mission.MissionStatus.STOPPED and h.operator_stop_engaged
    assert plant.state()["time_s"] - t0 >= h.config.release_hold_max_s
    assert abs(plant.state()["forward_speed_mps"]) < 0.05
