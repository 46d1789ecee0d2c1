"""sylva::sim's generated worlds stay what they were: a digest of three 30 m worlds (alley,
unstructured, uniform) over their ground truth JSON, ground truth rasters, a batch of ray
casts and terrain heights and gradients. The value was recorded from a build of 3220978 (the
mission matrix's stands); a change to generation, ray casting or the terrain changes it, and
then the mission eval's stands are not the ones its records were made on."""
import hashlib

import numpy as np

from sylva import sim

RECORDED = "1527faf994328a2234f5cb3b05932c730bcb30679966b4697c581d26193f1bcd"


def _digest():
    h = hashlib.sha256()
    for layout, seed in (("alley", 1), ("unstructured", 2), ("uniform", 3)):
        c = sim.ForestConfig()
        c.size_x_m = c.size_y_m = 30.0
        c.layout = layout
        c.seed = seed
        w = sim.ForestWorld.generate(c)
        h.update(w.ground_truth_json().encode())
        g = w.ground_truth_map(0.2)
        for name in ("terrain_height", "surface_class", "obstacle"):
            h.update(np.ascontiguousarray(np.asarray(g[name])).tobytes())
        rng = np.random.default_rng(0)
        o = np.column_stack([rng.uniform(0, 30, 2000), rng.uniform(0, 30, 2000), np.full(2000, 1.8)])
        d = rng.normal(size=(2000, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        for k in range(2000):
            hit = w.raycast(o[k], d[k], 60.0, k)
            h.update(repr(None if hit is None else (hit.range_m, hit.object_id, hit.surface_class)).encode())
        xs, ys = rng.uniform(-5, 35, 500), rng.uniform(-5, 35, 500)
        h.update(np.asarray(w.terrain_height(xs, ys)).tobytes())
        h.update(np.asarray([w.terrain_gradient(x, y) for x, y in zip(xs[:50], ys[:50])]).tobytes())
    return h.hexdigest()


def test_generated_worlds_are_unchanged():
    assert _digest() == RECORDED
