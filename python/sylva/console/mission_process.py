"""The mission in its own process, watched by the console.

The child process runs the demo's mission (sylva.demo_mission.run_mission: HarvestMission on
the MuJoCo machine, optionally behind the HEAP CAN bus) with a per-cycle hook. The hook
reads the operator's commands from a pipe between two control cycles (STOP, resume, abort)
and publishes the live state to a queue at a fixed wall-clock rate; it never waits for the
console, so a slow or closed browser cannot slow the mission. The console process keeps
the latest state and the whole history (events, driven path, planned paths), so every
browser, and one that reconnects, gets the current state.

Operator STOP: the hook calls HarvestMission.operator_stop(True) at the first cycle
boundary after the command arrived, which puts the machine in its safe stop before the
next command is sent: the simulated machine reads SafeStop in that cycle, the machine behind
the CAN bus in the next one (`stop` in the state records the cycles). While stopped, the
mission keeps ticking in real time (HarvestMission.tick holds the machine in its safe stop and
advances it), so the page sees it come to rest; resume releases the mission
(HarvestMission.operator_stop(False)), which releases the machine, waits as on every release
until the machine no longer reports the stop (HarvestMissionConfig.release_hold_max_s: behind
the CAN bus the release and the state that clears it cross the bus), and takes the
interrupted tree again from its first step.
"""
import multiprocessing
import os
import queue
import resource
import threading
import time
import traceback

from ..machine import MachineMode

#: Wall-clock period of the live-state updates the mission process sends (10 per second).
PUBLISH_PERIOD_S = 0.1
#: Control cycles between two samples of the driven path (0.2 s at the machine's 100 Hz).
PATH_SAMPLE_CYCLES = 20

#: What the tree being worked on is doing, by the running leaf of the behaviour tree.
PHASE_OF_TASK = {
    "next_tree": "waiting", "plan_approach": "planning", "follow_path": "driving", "retract_arm": "arm",
    "scan_tree": "scanning", "detect_tree": "scanning", "blind_target": "scanning", "grab_tree": "grabbing",
    "release_tree": "grabbing", "tree_done": "grabbing", "skip_tree": "skipped",
}


def _mode_name(mode):
    """A state's mode (the number of a sylva.machine.MachineMode) as the page shows it:
    manual, autonomous, safe_stop or fault."""
    return MachineMode(int(mode)).name.lower()


def _pose_list(p):
    return [float(p.x), float(p.y), float(p.yaw_rad)]


class _Watcher:
    """The per-cycle hook inside the mission process."""

    def __init__(self, commands, updates, targets):
        self.commands = commands
        self.updates = updates
        self.targets = targets
        self.parent = os.getppid()
        self.cycles = 0
        self.last_publish = 0.0
        self.t0 = time.monotonic()
        self.hm = self.simm = self.machine = None
        self.task = None
        self.phase = {t["id"]: "waiting" for t in targets}
        self.new_events = []
        self.new_path = []
        self.new_plans = []
        self.plans_seen = 0
        self.stop = None  # {"requested_cycle", "engaged_cycle", "mode_after", ...}
        self.abort = False
        self.dt = None

    # -- messages to the console --

    def say(self, message):
        self.updates.put(("log", message.rstrip()))

    def on_event(self, e):
        from .. import demo_mission as dm

        d = dm._event_dict(e)
        self.new_events.append(d)
        if e.tree in self.phase:
            if e.event == "started" and e.task in PHASE_OF_TASK:
                self.phase[e.tree] = PHASE_OF_TASK[e.task]
            elif e.event == "tree_grabbed":
                self.phase[e.tree] = "grabbed"
            elif e.event == "tree_skipped":
                self.phase[e.tree] = "skipped"
        if e.event == "started":
            self.task = {"task": e.task, "tree": e.tree, "since_s": e.time_s}
        if e.task == "plan_approach" and e.event == "path_planned" and self.hm is not None:
            p = self.hm.planned_paths()[self.plans_seen]
            self.plans_seen += 1
            self.new_plans.append({"tree_id": p["tree_id"], "attempt": p["attempt"],
                                   "approach_pose": list(p["approach_pose"]),
                                   "poses": [[float(v) for v in r[:2]] for r in p["poses"][::5]]})

    def snapshot(self, hm, simm, machine):
        st = simm.state()
        est = machine.estimate
        outcomes = {o["tree_id"]: o for o in hm.outcomes()}
        trees = []
        for t in self.targets:
            o = outcomes.get(t["id"], {})
            status = o.get("status", "pending")
            phase = self.phase.get(t["id"], "waiting")
            if status == "pending" and phase in ("grabbed", "skipped"):
                phase = "waiting"  # taken again after an operator stop
            trees.append({"id": t["id"], "status": status, "phase": status if status != "pending" else phase,
                          "reason": o.get("reason", ""), "detail": o.get("detail", ""),
                          "machine_time_s": o.get("machine_time_s", 0.0), "compute_time_s": o.get("compute_time_s", 0.0)})
        cur = hm.current_tree()
        return {
            "status": str(hm.status).split(".")[-1].lower(),
            "stop_engaged": bool(hm.operator_stop_engaged),
            "machine_time_s": float(st["time_s"]),
            "wall_time_s": time.monotonic() - self.t0,
            "cycles": self.cycles,
            "mode": _mode_name(st["mode"]),
            "speed_mps": float(st["forward_speed_mps"]),
            "yaw_rate_radps": float(st["yaw_rate_radps"]),
            "cabin_yaw_rad": float(st["cabin_yaw_rad"]),
            "pose": _pose_list(st["pose"]),
            "pose_estimate": _pose_list(est["pose"]),
            "localization": str(est["localization"]),
            "current_tree": cur["tree_id"] if cur else None,
            "task": self.task,
            "trees": trees,
            "stop": self.stop,
        }

    def publish(self, hm, simm, machine, force=False):
        now = time.monotonic()
        if not force and now - self.last_publish < PUBLISH_PERIOD_S:
            return
        self.last_publish = now
        msg = {"state": self.snapshot(hm, simm, machine), "events": self.new_events, "path": self.new_path,
               "plans": self.new_plans}
        self.new_events, self.new_path, self.new_plans = [], [], []
        self.updates.put(("update", msg))

    # -- the hook --

    def _command(self, timeout=0.0):
        try:
            if self.commands.poll(timeout):
                return self.commands.recv()
        except (EOFError, OSError):
            return "abort"  # the console went away
        if os.getppid() != self.parent:
            return "abort"
        return None

    def _sample_path(self, simm):
        # The machine's state is read only every PATH_SAMPLE_CYCLES cycles: the hook runs after
        # every cycle and must cost the mission next to nothing.
        if self.cycles % PATH_SAMPLE_CYCLES:
            return
        st = simm.state()
        t = float(st["time_s"])
        if self.new_path and self.dt is None and t > self.new_path[-1][0]:
            self.dt = (t - self.new_path[-1][0]) / PATH_SAMPLE_CYCLES
        p = st["pose"]
        self.new_path.append([t, float(p.x), float(p.y)])

    def __call__(self, hm, simm, machine):
        if self.hm is None:
            self.hm, self.simm, self.machine = hm, simm, machine
            for e in hm.events():  # what the first cycle did (planning runs in it) before the hook saw it
                self.on_event(e)
            hm.subscribe(self.on_event)
        self.cycles += 1
        self._sample_path(simm)
        cmd = self._command()
        if cmd == "stop":
            self._hold(hm, simm, machine)
        elif cmd == "abort":
            self.abort = True
        self.publish(hm, simm, machine, force=self.abort)
        return self.abort

    def _hold(self, hm, simm, machine):
        """Operator STOP until resume or abort: the mission stopped, ticked in real time (the
        machine in its safe stop)."""
        requested = self.cycles
        hm.operator_stop(True)
        mode = MachineMode(int(simm.state()["mode"]))
        # safe_stop_cycle: the cycle in which the machine itself (the simulator, behind the bus
        # with --machine can, where the stop crosses it in the next exchange) reads SafeStop.
        self.stop = {"requested_cycle": requested, "engaged_cycle": self.cycles,
                     "mode_at_engage": _mode_name(mode), "released": False,
                     "safe_stop_cycle": self.cycles if mode == MachineMode.SAFE_STOP else None,
                     "speed_at_engage_mps": float(simm.state()["forward_speed_mps"])}
        self.say("  operator STOP engaged at cycle {} (machine {})".format(self.cycles, self.stop["mode_at_engage"]))
        self.publish(hm, simm, machine, force=True)
        period = self.dt or 0.01
        while True:
            cmd = self._command(period)
            if cmd == "resume":
                hm.operator_stop(False)
                self.stop["released"] = True
                self.say("  operator STOP released: the mission takes the interrupted tree again")
                self.publish(hm, simm, machine, force=True)
                return
            if cmd == "abort":
                self.abort = True
                return
            hm.tick()  # standing in the safe stop while time goes on
            self.cycles += 1
            if self.stop["safe_stop_cycle"] is None and simm.state()["mode"] == int(MachineMode.SAFE_STOP):
                self.stop["safe_stop_cycle"] = self.cycles
            self._sample_path(simm)
            self.publish(hm, simm, machine)


def mission_main(spec, commands, updates):
    """Entry point of the mission process. `spec`: world_yaml, map_path, targets, out_dir,
    seed, planning_time_s, localization ("scans" or "machine"), cloud, machine ("sim" or "can"),
    watch (default true; false runs the same mission without the hook, the benchmark's
    reference), start ([x, y, yaw], map frame: where the machine stands, the console's start
    pose; without it demo_mission.run_mission's default), map_parameters (the map pipeline's
    YAML the map was made with: its traversability parameters go into the planning layers,
    as in the console's planning; without it the defaults)."""
    try:
        from .. import demo_mission as dm
        from .. import io, mapping, sim

        world = sim.ForestWorld.generate(sim.ForestConfig.load(spec["world_yaml"]))
        grid = mapping.load_map(spec["map_path"])
        prior = None
        if spec.get("localization") == "scans" and spec.get("cloud"):
            prior = dm.localization_map(io.read_point_cloud(spec["cloud"]))
        targets = spec["targets"]
        # The console's planning layers: the map's traversability parameters (None: the defaults).
        trav = mapping.MapPipelineConfig.from_yaml(spec["map_parameters"]).traversability \
            if spec.get("map_parameters") else None
        cfg = dm.mission_config(planning_time_s=spec.get("planning_time_s", 5.0), seed=spec.get("seed", 1),
                                traversability=trav)
        watcher = _Watcher(commands, updates, targets) if spec.get("watch", True) else None
        out = spec["out_dir"]
        updates.put(("started", {"targets": targets, "pid": os.getpid()}))
        res = dm.run_mission(world, grid, targets, out, seed=spec.get("seed", 1), config=cfg,
                             say_fn=watcher.say if watcher else lambda m: updates.put(("log", m)),
                             can_log=os.path.join(out, "can_bus.log") if spec.get("machine") == "can" else None,
                             prior_map=prior, on_cycle=watcher,
                             start=tuple(spec["start"]) if spec.get("start") is not None else None)
        summary = dm.summarize(res, targets)
        dm.write_json(os.path.join(out, "summary.json"), summary)
        if watcher is not None and watcher.hm is not None:  # the last state, with the last outcome
            watcher.publish(watcher.hm, watcher.simm, watcher.machine, force=True)
        cpu = resource.getrusage(resource.RUSAGE_SELF)
        updates.put(("finished", {"status": res["status"], "trees_grabbed": summary["trees_grabbed"],
                                  "process_cpu_s": cpu.ru_utime + cpu.ru_stime,
                                  "trees_selected": summary["trees_selected"], "times": summary["times"],
                                  "trees": summary["trees"], "summary": os.path.join(out, "summary.json")}))
    except Exception as exc:  # reported to the console, which shows it; the process ends
        updates.put(("error", "{}: {}".format(type(exc).__name__, exc), traceback.format_exc()))


class MissionRunner:
    """The console's handle on the mission process: start, operator commands, and the live
    state (the latest snapshot plus the history every browser can catch up from)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._proc = None
        self._commands = None
        self._reader = None
        self.run_id = 0
        self.version = 0
        self._reset()

    def _reset(self):
        self.state = {"status": "none"}
        self.phase = "idle"  # idle, preparing, running, finished, failed, aborted
        self.targets = []
        self.events = []
        self.path = []
        self.plans = []
        self.log = []
        self.result = None
        self.error = None
        self.machine = None

    @property
    def active(self):
        """A run is being prepared or runs (its process may still be ending after it reported)."""
        return self._proc is not None and self._proc.is_alive() and self.phase in ("preparing", "running")

    def start(self, spec):
        """Starts a mission process (ValueError if one is running)."""
        with self._lock:
            if self.active:
                raise ValueError("a mission is running (stop and abort it first)")
            if self._proc is not None and self._proc.is_alive():  # the last run reported its end
                self._proc.join(10.0)
                if self._proc.is_alive():
                    self._proc.terminate()
                    self._proc.join(5.0)
            self._reset()
            self.run_id += 1
            self.phase = "preparing"
            self.targets = list(spec["targets"])
            self.machine = spec.get("machine", "sim")
            self.version += 1
            ctx = multiprocessing.get_context("spawn")  # a fresh interpreter: no server threads forked
            parent, child = ctx.Pipe()
            updates = ctx.Queue()
            self._proc = ctx.Process(target=mission_main, args=(spec, child, updates), daemon=True,
                                     name="sylva-mission-{}".format(self.run_id))
            self._proc.start()
            child.close()
            self._commands = parent
            self._reader = threading.Thread(target=self._read, args=(self._proc, updates, self.run_id), daemon=True)
            self._reader.start()
        return self.run_id

    def command(self, name):
        """'stop', 'resume' or 'abort' to the running mission (ValueError if none runs)."""
        if name not in ("stop", "resume", "abort"):
            raise ValueError("unknown mission command '{}' (stop, resume, abort)".format(name))
        with self._lock:
            if not self.active or self._commands is None:
                raise ValueError("no mission is running")
            self._commands.send(name)
            self.log.append("operator: {}".format(name.upper()))
            self.version += 1

    def _read(self, proc, updates, run_id):
        while True:
            try:
                msg = updates.get(timeout=0.5)
            except queue.Empty:
                if not proc.is_alive():
                    with self._lock:
                        if run_id == self.run_id and self.phase in ("preparing", "running"):
                            self.phase = "failed"
                            self.error = self.error or "the mission process ended (exit code {})".format(proc.exitcode)
                            self.version += 1
                    return
                continue
            with self._lock:
                if run_id != self.run_id:
                    return
                kind = msg[0]
                if kind == "update":
                    m = msg[1]
                    self.phase = "running" if self.phase == "preparing" else self.phase
                    self.state = m["state"]
                    self.events.extend(m["events"])
                    self.path.extend(m["path"])
                    self.plans.extend(m["plans"])
                elif kind == "log":
                    self.log.append(msg[1])
                elif kind == "started":
                    self.phase = "running"
                elif kind == "finished":
                    self.result = msg[1]
                    self.phase = {"finished": "finished", "interrupted": "aborted",
                                  "stopped": "stopped"}.get(msg[1]["status"], "failed")
                elif kind == "error":
                    self.phase = "failed"
                    self.error = msg[1]
                    self.log.append("mission failed: " + msg[1])
                self.version += 1
                if kind in ("finished", "error"):
                    return

    def snapshot(self, since=None):
        """The live state; with `since` (counts of events, path points, plans and log lines the
        caller already has) only what is new."""
        e0, p0, q0, l0 = since or (0, 0, 0, 0)
        with self._lock:
            return {
                "run": self.run_id, "version": self.version, "phase": self.phase, "machine": self.machine,
                "targets": self.targets if not since else None,
                "state": self.state, "error": self.error, "result": self.result,
                "events": self.events[e0:], "path": self.path[p0:], "plans": self.plans[q0:], "log": self.log[l0:],
                "counts": [len(self.events), len(self.path), len(self.plans), len(self.log)],
            }

    def live(self):
        """The live state without the history: what a polling client needs."""
        with self._lock:
            return {"run": self.run_id, "version": self.version, "phase": self.phase, "machine": self.machine,
                    "state": self.state, "error": self.error, "result": self.result,
                    "counts": [len(self.events), len(self.path), len(self.plans), len(self.log)]}

    def close(self, timeout_s=5.0):
        """Aborts a running mission and waits for its process to end."""
        proc = self._proc
        if proc is None:
            return
        if proc.is_alive():
            try:
                self._commands.send("abort")
            except (OSError, ValueError):
                pass
            proc.join(timeout_s)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout_s)
