"""Pictures for reports and docs (matplotlib, headless)."""
import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def map_extent(grid):
    """(left, right, bottom, top) of a GridMap in source coordinates (its corners through
    sylva.planning.map_to_source), for imshow(origin='lower')."""
    from . import planning

    x0, y0 = planning.map_to_source(grid, np.asarray(grid.min_corner, float))
    x1, y1 = planning.map_to_source(grid, np.asarray(grid.max_corner, float))
    return (float(x0), float(x1), float(y0), float(y1))


def save_map_overview(grid, path, trees=None, trajectory=None, title=None):
    """Elevation, traversability and occupancy side by side, with optional true tree
    positions (list of (x, y)) and a walk trajectory ((N, 2) array) drawn on top."""
    plt = _pyplot()
    panels = [("elevation", "viridis", None, None, "elevation [m]"),
              ("traversability", "RdYlGn", 0.0, 1.0, "traversability"),
              ("occupancy", "gray_r", 0.0, 1.0, "occupancy (1 = obstacle)")]
    panels = [p for p in panels if grid.has(p[0])]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 5.0), constrained_layout=True)
    axes = np.atleast_1d(axes)
    extent = map_extent(grid)
    for ax, (layer, cmap, vmin, vmax, label) in zip(axes, panels):
        data = np.asarray(grid[layer], dtype=np.float64)
        if layer == "elevation":
            data = data + float(grid.geo_origin[2])
        im = ax.imshow(data, origin="lower", extent=extent, cmap=cmap, vmin=vmin, vmax=vmax, interpolation="nearest")
        fig.colorbar(im, ax=ax, shrink=0.8, label=label)
        if trees is not None and len(trees):
            t = np.asarray(trees, dtype=np.float64)
            ax.scatter(t[:, 0], t[:, 1], s=12, facecolors="none", edgecolors="magenta", linewidths=0.8,
                       label="true trunks")
        if trajectory is not None and len(trajectory):
            tr = np.asarray(trajectory, dtype=np.float64)
            ax.plot(tr[:, 0], tr[:, 1], "-", color="cyan", linewidth=0.8, label="mapping walk")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal")
    if trees is not None or trajectory is not None:
        axes[0].legend(loc="upper right", fontsize=7)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
