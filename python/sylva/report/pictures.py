"""Pictures of a simulated harvesting mission. Every function takes plain data (numpy
arrays, lists of dicts) so it also works on a mission log read back from disk."""
import numpy as np

TREE_COLOURS = {"grabbed": "tab:green", "grabbed_blind": "tab:olive", "skipped": "tab:red", "pending": "tab:gray"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _legend(ax, fontsize):
    """A legend when something was drawn with a label (a mission that never drove has none)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize=fontsize)


def _background(ax, grid, layer="occupancy"):
    if grid is None or not grid.has(layer):
        return
    from ..plots import map_extent

    data = np.asarray(grid[layer], dtype=np.float64)
    ax.imshow(data, origin="lower", extent=map_extent(grid), cmap="gray_r", vmin=0.0, vmax=1.0,
              interpolation="nearest", alpha=0.55)


def plot_paths(path_png, grid, driven, planned=(), trees=(), outcomes=(), faults=(), title=None):
    """Planned paths (list of (N, 2+) arrays) against the driven trajectory ((N, 2+) array,
    map frame), the target trees with their outcome, and injected obstacles."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8.5, 7.5), constrained_layout=True)
    _background(ax, grid)
    for i, p in enumerate(planned):
        p = np.asarray(p, dtype=float)
        if len(p):
            ax.plot(p[:, 0], p[:, 1], "--", color="tab:blue", lw=1.2, label="planned" if i == 0 else None)
            ax.plot(p[-1, 0], p[-1, 1], "x", color="tab:blue", ms=7, label="approach pose" if i == 0 else None)
    d = np.asarray(driven, dtype=float)
    if len(d):
        ax.plot(d[:, 0], d[:, 1], "-", color="tab:orange", lw=1.6, label="driven (ground truth)")
        ax.plot(d[0, 0], d[0, 1], "o", color="k", ms=6, label="start")
    status = {o["tree_id"]: o.get("status", "pending") for o in outcomes}
    for t in trees:
        st = status.get(t["id"], "pending")
        ax.scatter([t["x"]], [t["y"]], s=90, marker="*", color=TREE_COLOURS.get(st, "tab:gray"), edgecolors="k",
                   linewidths=0.5, zorder=5)
        ax.annotate("{} ({})".format(t["id"], st), (t["x"], t["y"]), textcoords="offset points", xytext=(5, 5),
                    fontsize=7)
    for f in faults:
        if f.get("kind") == "obstacle":
            ax.add_patch(plt.Circle(tuple(f["position_m"]), f.get("radius_m", 0.5), color="tab:purple", alpha=0.7))
            ax.annotate("obstacle", tuple(f["position_m"]), fontsize=7, color="tab:purple")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    _legend(ax, fontsize=8)
    ax.set_title(title or "planned vs driven paths")
    fig.savefig(path_png, dpi=110)
    plt.close(fig)


def plot_detections(path_png, grid, truth, detections, selected=(), title=None):
    """Detected stems (dicts x, y, dbh_m) against the true trees (x, y, dbh_m), the
    selected targets ringed."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8.5, 7.5), constrained_layout=True)
    _background(ax, grid)
    if len(truth):
        t = np.array([[a["x"], a["y"], a.get("dbh_m", 0.3)] for a in truth])
        ax.scatter(t[:, 0], t[:, 1], s=600 * t[:, 2] ** 2 + 8, facecolors="none", edgecolors="tab:gray",
                   label="true trunks ({})".format(len(t)))
    if len(detections):
        dd = np.array([[a["x"], a["y"], a.get("dbh_m", 0.3)] for a in detections])
        ax.scatter(dd[:, 0], dd[:, 1], s=10, color="tab:blue", label="detected ({})".format(len(dd)))
    for i, s in enumerate(selected):
        ax.scatter([s["x"]], [s["y"]], s=160, facecolors="none", edgecolors="tab:red", linewidths=1.8,
                   label="selected" if i == 0 else None)
        ax.annotate(s["id"], (s["x"], s["y"]), textcoords="offset points", xytext=(6, 6), fontsize=8, color="tab:red")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    _legend(ax, fontsize=8)
    ax.set_title(title or "tree detection on the mapping cloud")
    fig.savefig(path_png, dpi=110)
    plt.close(fig)


def plot_arm(path_png, samples, phases=(), title=None):
    """Arm manoeuvres: boom, dipper, telescope, cabin yaw and gripper opening over machine
    time. `samples` is an (N, 6) array [t, boom, dipper, telescope, cabin_yaw, opening];
    `phases` a list of (t0, t1, label) shaded behind."""
    plt = _pyplot()
    s = np.asarray(samples, dtype=float).reshape(-1, 6)
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True, constrained_layout=True)
    for t0, t1, label in phases:
        for ax in axes:
            ax.axvspan(t0, t1, color="tab:green" if "grab" in label else "tab:blue", alpha=0.08)
        axes[0].text(t0, 1.0, label, transform=axes[0].get_xaxis_transform(), fontsize=6, rotation=90, va="top")
    if len(s):
        axes[0].plot(s[:, 0], s[:, 1], label="boom [rad]")
        axes[0].plot(s[:, 0], s[:, 2], label="dipper [rad]")
        axes[0].plot(s[:, 0], s[:, 4], label="cabin yaw [rad]")
        axes[1].plot(s[:, 0], s[:, 3], color="tab:purple", label="telescope [m]")
        axes[2].plot(s[:, 0], s[:, 5], color="tab:brown", label="gripper opening (1 = open)")
    for ax in axes:
        _legend(ax, fontsize=7)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("machine time [s]")
    axes[0].set_title(title or "arm manoeuvres")
    fig.savefig(path_png, dpi=110)
    plt.close(fig)


def timeline_rows(events):
    """(tree, task, t0, t1, result) rows from mission log events (dicts with t/time_s,
    tree, task, event, duration_s): one row per finished task."""
    rows = []
    for e in events:
        ev = e.get("event", "")
        if ev not in ("succeeded", "failed", "halted"):
            continue
        t1 = float(e.get("t", e.get("time_s", 0.0)))
        dur = float(e.get("duration_s", 0.0) or 0.0)
        rows.append((e.get("tree", ""), e.get("task", ""), t1 - dur, t1, ev))
    return rows


def plot_timeline(path_png, events, faults=(), title=None):
    """Gantt chart of the mission tasks (one lane per task type), coloured by result, with
    injected faults marked."""
    plt = _pyplot()
    rows = timeline_rows(events)
    tasks = []
    for r in rows:
        if r[1] not in tasks:
            tasks.append(r[1])
    fig, ax = plt.subplots(figsize=(11, 0.45 * max(4, len(tasks)) + 1.5), constrained_layout=True)
    colours = {"succeeded": "tab:green", "failed": "tab:red", "halted": "tab:orange"}
    for tree, task, t0, t1, res in rows:
        y = tasks.index(task)
        ax.barh(y, max(t1 - t0, 0.2), left=t0, color=colours.get(res, "tab:gray"), edgecolor="k", linewidth=0.3)
        if t1 - t0 > 8:
            ax.text(t0 + 0.5, y, tree, va="center", fontsize=6)
    for f in faults:
        if f.get("active"):
            ax.axvline(f["time_s"], color="tab:purple", lw=1.0, ls=":")
            ax.text(f["time_s"], len(tasks) - 0.5, f["kind"], rotation=90, fontsize=7, color="tab:purple", va="top")
    ax.set_yticks(range(len(tasks)))
    ax.set_yticklabels(tasks, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("machine time [s]")
    ax.set_title(title or "mission timeline (green: succeeded, red: failed, orange: halted)")
    ax.grid(axis="x", alpha=0.3)
    fig.savefig(path_png, dpi=110)
    plt.close(fig)
