"""A uniform stand whose centre is a pocket, shared by the tests of the demo's start search
(test_mission_selection.py) and of the console's start (test_console_stand.py): a start near
the centre is valid (footprint free, a path out) but reaches no tree."""
import numpy as np

from sylva import mapping, sim


def pocket_stand():
    """(config, grid, trees, stem): the sim.ForestConfig of a 40 m uniform stand (seed 2,
    0.005 trees/m^2); a 0.2 m map whose stem and occupancy layers hold a closed ring of 90
    trunks 7 m around the centre (the layout's preferred start) and the three trees to
    harvest outside it, elevation 0; the trees' (x, y); the stem layer as an array."""
    c = sim.ForestConfig()
    c.size_x_m = c.size_y_m = 40.0
    c.layout = "uniform"
    c.density_trees_per_m2 = 0.005
    c.seed = 2
    g = mapping.GridMap.from_bounds([0.0, 0.0], [40.0, 40.0], 0.2)
    yy, xx = np.mgrid[0:g.cells_y, 0:g.cells_x]
    px, py = (xx + 0.5) * 0.2, (yy + 0.5) * 0.2
    ring = [(20 + 7.0 * np.cos(a), 20 + 7.0 * np.sin(a), 0.25) for a in np.linspace(0, 2 * np.pi, 90, False)]
    trees = [(6.0, 12.0), (6.0, 28.0), (34.0, 12.0)]
    stem = np.zeros(px.shape, np.float32)
    for x, y, r in ring + [(x, y, 0.2) for x, y in trees]:
        stem[np.hypot(px - x, py - y) <= r] = 1.0
    g.set("occupancy", stem.copy())
    g.set("stem", stem)
    g.set("elevation", np.zeros(px.shape, np.float32))
    return c, g, trees, stem
