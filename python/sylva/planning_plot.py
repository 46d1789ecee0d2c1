"""Plots of base plans over occupancy maps (matplotlib, Agg backend)."""
import math

import numpy as np


def _axes_extent(grid):
    lo = np.asarray(grid.min_corner, dtype=float)
    hi = np.asarray(grid.max_corner, dtype=float)
    return [lo[0], hi[0], lo[1], hi[1]]


def draw_occupancy(ax, occupancy, extent):
    """Obstacles black, free light grey, unknown white-ish."""
    img = np.full(occupancy.shape + (3,), 0.85)
    img[np.isnan(occupancy)] = (1.0, 1.0, 0.95)
    img[occupancy >= 0.5] = (0.0, 0.0, 0.0)
    ax.imshow(img, origin="lower", extent=extent, interpolation="nearest")


def draw_pose(ax, pose, colour, length=2.5, **kw):
    """Draws a pose (x, y in m, yaw in rad) as an arrow of ``length`` m on matplotlib axes."""
    x, y, yaw = pose
    ax.arrow(x, y, length * math.cos(yaw), length * math.sin(yaw), width=0.25, color=colour,
             length_includes_head=True, **kw)


def plot_plan(path_png, grid, plan, start, tree, footprint=None, title=None, targets=None, layer="occupancy"):
    """Writes a PNG of `plan` (a sylva.planning.PlanResult) over the map's `layer` (the
    layer the footprints were checked on)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    occ = np.asarray(grid[layer])
    fig, ax = plt.subplots(figsize=(8, 8 * occ.shape[0] / max(occ.shape[1], 1) + 0.5))
    draw_occupancy(ax, occ, _axes_extent(grid))
    if targets is not None and len(targets):
        t = np.asarray(targets)
        ax.plot(t[:, 0], t[:, 1], "o", color="red", ms=3, label="targets")
    if plan is not None and plan.approach.num_candidates:
        cand = plan.approach.pose_array
        if len(cand):
            ax.quiver(cand[:, 0], cand[:, 1], np.cos(cand[:, 2]), np.sin(cand[:, 2]), color="tab:blue",
                      alpha=0.35, scale=40, width=0.002, label="feasible approach poses")
    if plan is not None and plan.success():
        arr = plan.path_array()
        fwd = arr[:, 3] > 0
        ax.plot(np.where(fwd, arr[:, 0], np.nan), np.where(fwd, arr[:, 1], np.nan), "-", color="green",
                lw=2, label="forward")
        ax.plot(np.where(~fwd, arr[:, 0], np.nan), np.where(~fwd, arr[:, 1], np.nan), "-", color="orange",
                lw=2, label="backward")
        ap = plan.approach_pose
        draw_pose(ax, (ap.x, ap.y, ap.yaw_rad), "red")
        if footprint is not None:
            fp = np.array([list(v) for v in footprint.transformed(ap).vertices] + [list(footprint.transformed(ap).vertices[0])])
            ax.plot(fp[:, 0], fp[:, 1], "-", color="red", lw=1)
    draw_pose(ax, start, "blue")
    ax.plot([tree[0]], [tree[1]], "o", mfc="none", mec="orange", ms=14, mew=2, label="tree")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    if title:
        ax.set_title(title)
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path_png, dpi=110)
    plt.close(fig)
