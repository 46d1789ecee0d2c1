"""sylva eval mission's figures: the matrix pooled from runs of its parts (--combine) is the
matrix one run gives, and runs that do not fit together are refused."""
import pytest

from sylva.evaluation import mission as mission_eval


def _tree(status, err, cpu=0.3, detail=""):
    return {"id": "t", "status": status, "reason": None if status == "grabbed" else "no_plan", "detail": detail,
            "machine_time_s": 50.0, "compute_time_s": 2.0, "compute_cpu_s": cpu, "machine_step_time_s": 10.0,
            "sensor_time_s": 1.0, "compute_by_task_s": {"plan_approach": 0.1}, "true_axis_error_m": err,
            "grasp_error_m": err, "detected": True}


def _row(layout, density, seed, trees):
    return {"seed": seed, "layout": layout, "density": density, "selected": len(trees),
            "grabbed": sum(t["status"] == "grabbed" for t in trees), "status": "finished", "trees": trees}


def _run(rows, **kw):
    layouts = [l for l in mission_eval.LAYOUTS if any(r["layout"] == l for r in rows)]
    densities = sorted({r["density"] for r in rows})
    args = dict(resolution_m=0.1, trees=5, size_m=40.0, localization="machine")
    args.update(kw)
    return mission_eval.matrix_result(rows, layouts, densities, sorted({r["seed"] for r in rows}), **args)


def test_combined_parts_give_the_whole_matrix():
    rows = [_row("alley", 0.1, 1, [_tree("grabbed", 0.02), _tree("grabbed", 0.15)]),
            _row("alley", 0.1, 2, [_tree("grabbed", 0.03), _tree("skipped", None, detail="no_approach_pose: x")]),
            _row("uniform", 0.3, 1, [_tree("skipped", None, cpu=1.5)])]
    whole = _run(rows)
    pooled = mission_eval.combine([_run(rows[:1]), _run(rows[1:])])
    assert pooled["cells"] == whole["cells"] and pooled["all"] == whole["all"]
    alley, uniform = pooled["cells"]
    assert (alley["trees_selected"], alley["trees_feasible"], alley["trees_grabbed"], alley["trees_within_0_1m"]) == \
        (4, 3, 3, 2)
    assert alley["meets_targets"]["grabbed_share_of_feasible_ge_0_95"]
    assert not alley["meets_targets"]["within_0_1m_share_of_grabbed_ge_0_95"]
    # Above 0.2 trees/m^2 only the computing is judged (the grab shares against the planner's own).
    assert uniform["meets_targets"] == {"compute_cpu_per_tree_max_s_le_1": False}


def test_combine_refuses_runs_that_do_not_fit():
    a = _run([_row("alley", 0.1, 1, [_tree("grabbed", 0.02)])])
    with pytest.raises(ValueError, match="more than one run"):
        mission_eval.combine([a, a])
    b = _run([_row("alley", 0.1, 2, [_tree("grabbed", 0.02)])], size_m=30.0)
    with pytest.raises(ValueError, match="differ in size_m"):
        mission_eval.combine([a, b])
    with pytest.raises(ValueError, match="no results"):
        mission_eval.combine([])


def test_a_tree_left_pending_by_a_failed_mission_gives_the_missions_failure_as_its_reason():
    """A tree the mission never finished because the mission failed (a safe stop) is not
    grabbed with the failure named, in the cell's not_grabbed and in the table."""
    from sylva import demo_mission as dm

    events = [{"t": 295.7, "tree": "t5", "task": "retract_arm", "event": "started", "detail": ""},
              {"t": 300.09, "tree": "t5", "task": "retract_arm", "event": "halted", "detail": "halted by the behavior tree"},
              {"t": 300.09, "tree": "t5", "task": "mission", "event": "failed",
               "detail": "machine fault (faults 0x100: localization lost)"}]
    why = dm.mission_failure(events)
    assert why == "machine fault (faults 0x100: localization lost) at t = 300.1 s, halting t5's retract_arm"
    assert dm.mission_failure(events[:2]) is None
    pending = dict(_tree("pending", None), reason="mission_failed", detail=why)
    rows = [dict(_row("unstructured", 0.05, 3, [_tree("grabbed", 0.02), pending]), status="failed")]
    cell = mission_eval.figures(rows)
    assert cell["not_grabbed"] == {"pending: mission_failed (" + why + ")": 1}, cell["not_grabbed"]
    # A tree without a reason says that no reason was recorded, never an empty "pending: ".
    bare = dict(_tree("pending", None), reason="")
    assert mission_eval.figures([_row("alley", 0.1, 1, [bare])])["not_grabbed"] == {"pending: no reason recorded": 1}


def test_the_localization_figures_count_the_partial_fixes():
    """The partial fixes (a registration unconstrained along one direction) are summed over the
    seeds; a seed recorded before they were counted adds none."""
    icp = {"scans": 10, "fixes_accepted": 10, "fixes_rejected": 0, "icp_not_ok": 1, "cpu_s": 0.1}
    rows = [dict(_row("alley", 0.1, s, []), machine_time_s=60.0, localization={"icp": dict(icp, **extra)})
            for s, extra in ((1, {"partial_fixes": 3}), (2, {}))]
    loc = mission_eval._localization_figures(rows, "scans")
    assert loc["partial_fixes"] == 3 and loc["icp_not_ok"] == 2 and loc["scans"] == 20


def test_stand_model_standgen_refuses_an_explicit_layouts_naming_both():
    """standgen's stands have their own layout: an explicit --layouts is refused with both
    options named, before anything runs (it used to be replaced without a word)."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "sylva", "eval", "mission", "--stand-model", "standgen", "--layouts",
                        "alley", "--seeds", "1"], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
    assert "--layouts alley with --stand-model standgen" in r.stderr, r.stderr
    h = subprocess.run([sys.executable, "-m", "sylva", "eval", "mission", "--help"], capture_output=True, text=True,
                       timeout=120)
    assert "refused with --stand-model standgen" in " ".join(h.stdout.split()), h.stdout


def test_a_grab_whose_jaws_hold_another_stem_or_none_is_not_counted_grabbed():
    """The mission's jaw sensor said grabbed, the simulator's ground truth has another stem (or
    none) between the jaws: not grabbed, not within 0.1 m, and named in not_grabbed."""
    wrong = dict(_tree("grabbed", 0.526), holds_target=False, held_tree_ids=[17])
    empty = dict(_tree("grabbed_blind", 0.3), holds_target=False, held_tree_ids=[])
    good = dict(_tree("grabbed", 0.02), holds_target=True, held_tree_ids=[4])
    unknown = _tree("grabbed", 0.03)  # no ground truth to compare: the mission's word stands
    cell = mission_eval.figures([_row("alley", 0.1, 5, [wrong, empty, good, unknown])])
    assert cell["trees_grabbed"] == 2
    assert cell["trees_within_0_1m"] == 2
    assert cell["grabbed_not_holding_target"] == 2
    assert cell["grabbed_blind"] == 0
    assert cell["not_grabbed"] == {"grabbed: the jaws hold true tree(s) [17], not the target": 1,
                                   "grabbed_blind: the jaws hold no stem, not the target": 1}, cell["not_grabbed"]


def test_the_machine_touching_trunks_is_counted_per_cell_by_part_with_its_peak_force():
    touch = lambda part, f: {"part": part, "tree_id": 7, "start_s": 1.0, "end_s": 1.5,  # noqa: E731
                             "peak_force_n": f, "where": [1.0, 2.0]}
    a = _row("alley", 0.1, 1, [_tree("grabbed", 0.02)])
    a["trunk_contacts"] = [touch("wheel_rr", 113.7e3), touch("telescope", 4.5e3)]
    b = _row("alley", 0.1, 2, [_tree("grabbed", 0.03)])
    b["trunk_contacts"] = []
    cell = _run([a, b])["cells"][0]
    assert cell["trunk_touches"] == 2
    assert cell["trunk_touches_by_part"] == {"telescope": 1, "wheel_rr": 1}
    assert cell["trunk_touch_peak_force_n"] == pytest.approx(113.7e3)
    assert "2 (telescope x1, wheel_rr x1; peak 113.7 kN)" in mission_eval._markdown(_run([a, b]))
    b["trunk_contacts"] = []
    a["trunk_contacts"] = []
    clean = _run([a, b])["cells"][0]
    assert (clean["trunk_touches"], clean["trunk_touch_peak_force_n"]) == (0, None)
    # A cell where no mission ran has no count either.
    nothing = _row("uniform", 0.3, 1, [])
    nothing.update(status="no_start", why="no valid start")
    assert _run([nothing])["cells"][0]["trunk_touches"] is None
    # A seed row of a run that did not record touches leaves the count unknown, not zero.
    del b["trunk_contacts"]
    unknown = _run([a, b])
    assert unknown["cells"][0]["trunk_touches"] is None
    row = [line for line in mission_eval._markdown(unknown).splitlines() if line.startswith("| alley |")][0]
    assert row.split(" | ")[-3] == "-"  # the trunk-touch column, before the tilt error and "not grabbed"


class _Pose:
    def __init__(self, roll, pitch):
        self._rpy = [roll, pitch, 0.3]

    def rpy(self):
        return self._rpy


class _Sim:
    def __init__(self):
        self.roll, self.pitch = 0.0, 0.0
        self.loads = [30e3, 30e3, 30e3, 30e3]

    def true_pose(self):
        return _Pose(self.roll, self.pitch)

    def state(self):
        return {"legs": [{"contact_force_n": f} for f in self.loads]}


class _Estimating:
    def __init__(self):
        self.estimate = {"time_s": 0.0, "rpy": [0.0, 0.0, 0.3]}


class _Mission:
    def __init__(self):
        self.callbacks = []

    def subscribe(self, cb):
        self.callbacks.append(cb)

    def emit(self, task, event, tree):
        for cb in self.callbacks:
            cb(type("Event", (), {"task": task, "event": event, "tree": tree})())


def test_the_estimated_tilt_is_compared_with_the_true_one_at_the_plan_and_the_grasp():
    """TiltRecorder, run_mission's on_cycle hook: per tree the estimate's roll/pitch minus the
    simulator's true ones when the grab is planned and when the jaws have closed (a retried
    grab: its last plan), the changes between them; the cell's p95 / max of |error| at the grasp
    in the figures and the table."""
    rec, hm, simm, machine = mission_eval.TiltRecorder(every=2), _Mission(), _Sim(), _Estimating()
    assert rec(hm, simm, machine) is False
    machine.estimate["rpy"] = [0.0, 0.2, 0.3]  # sampled on the second cycle: the run's largest pitch error
    assert rec(hm, simm, machine) is False
    machine.estimate["rpy"] = [0.7, 0.7, 0.3]  # not a sampled cycle
    assert rec(hm, simm, machine) is False
    assert len(hm.callbacks) == 1  # subscribed once
    assert rec.max_error_rad == pytest.approx([0.0, 0.2])
    machine.estimate["rpy"] = [0.02, -0.03, 0.3]
    simm.roll, simm.pitch = 0.05, -0.05
    hm.emit("grab_tree", "started", "t")  # a first plan, then a retry
    machine.estimate["rpy"] = [0.01, -0.01, 0.3]
    hm.emit("grab_tree", "started", "t")
    hm.emit("drive", "succeeded", "t")  # other tasks are not sampled
    machine.estimate["rpy"] = [0.09, -0.02, 0.3]
    simm.roll, simm.pitch = 0.06, -0.08
    simm.loads = [0.0, 60e3, 30e3, 30e3]
    hm.emit("grab_tree", "succeeded", "t")
    f = rec.tree_figures("t")
    assert f.pop("wheel_loads_at_plan_n") == [30e3] * 4
    assert f.pop("wheel_loads_at_grasp_n") == [0.0, 60e3, 30e3, 30e3]
    assert f["tilt_error_at_plan_rad"] == pytest.approx([0.01 - 0.05, -0.01 + 0.05])
    assert f["tilt_error_at_grasp_rad"] == pytest.approx([0.09 - 0.06, -0.02 + 0.08])
    assert f["tilt_change_estimated_rad"] == pytest.approx([0.08, -0.01])
    assert f["tilt_change_true_rad"] == pytest.approx([0.01, -0.03])
    assert rec.tree_figures("other") == {"tilt_error_at_plan_rad": None, "tilt_error_at_grasp_rad": None,
                                         "tilt_change_estimated_rad": None, "tilt_change_true_rad": None,
                                         "wheel_loads_at_plan_n": None, "wheel_loads_at_grasp_n": None}
    a = dict(_tree("grabbed", 0.02), **f)
    b = dict(_tree("grabbed", 0.03), tilt_error_at_grasp_rad=[-0.01, 0.004], tilt_error_at_plan_rad=[0.0, 0.0])
    skipped = dict(_tree("skipped", None), tilt_error_at_grasp_rad=[0.5, 0.5])  # not grabbed: not counted
    row = _row("alley", 0.1, 1, [a, b, skipped])
    row["tilt_error_max_rad"] = rec.max_error_rad
    other = _row("alley", 0.1, 2, [])
    other["tilt_error_max_rad"] = [0.1, 0.05]
    r = _run([row, other])
    cell = r["cells"][0]
    assert cell["tilt_error_max_over_runs_rad"] == pytest.approx([0.1, 0.2])
    assert cell["tilt_error_at_grasp_rad"]["roll"]["max"] == pytest.approx(0.03)
    assert cell["tilt_error_at_grasp_rad"]["pitch"]["max"] == pytest.approx(0.06)
    assert cell["tilt_error_at_grasp_rad"]["roll"]["n"] == 2
    assert cell["tilt_error_at_plan_rad"]["pitch"]["max"] == pytest.approx(0.04)
    row = [line for line in mission_eval._markdown(r).splitlines() if line.startswith("| alley |")][0]
    roll = cell["tilt_error_at_grasp_rad"]["roll"]["p95"]
    pitch = cell["tilt_error_at_grasp_rad"]["pitch"]["p95"]
    assert row.split(" | ")[-2] == "{:.4f} (0.0300) / {:.4f} (0.0600)".format(roll, pitch)
