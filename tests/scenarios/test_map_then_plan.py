"""Scenario (CI): `sylva map` then `sylva plan --tree X,Y` gives the mission's answer for trunks
of 0.2-0.8 m DBH, on both stand generators (sylva::sim through `sylva sim world`, and the
independent numpy model sylva.standgen). The trees tested stand at least 5 m from every other
stem with open ground around them, and the start is the valid pose nearest a point 10 m
away, so an approach pose and a path exist; before the arm slab ended at the edge of the
target's own trunk, `sylva plan` found no approach pose for most trunks above 0.35 m
("450 of 450 candidates unreachable")."""
import csv
import json
import os

import numpy as np
import pytest

from sylva import cli, core, planning, standgen
from sylva.commands.plan import load_planning_map

BINS = [(0.2, 0.35), (0.35, 0.5), (0.5, 0.65), (0.65, 0.81)]


def _sim_stand(folder):
    """sylva::sim: a sparse uniform stand with trunk radii 0.1-0.4 m and no clutter."""
    cfg = os.path.join(folder, "forest.yaml")
    with open(cfg, "w") as f:
        f.write("trunk_radius_min_m: 0.1\ntrunk_radius_max_m: 0.4\n")
    # Seed 5 holds trunks 5 m from any other in each DBH bin of 0.2-0.8 m.
    assert cli.main(["sim", "world", "-o", folder, "--seed", "5", "--size", "40,40", "--density", "0.02",
                     "--layout", "uniform", "--clutter", "none", "--config", cfg]) == 0
    gt = json.load(open(os.path.join(folder, "ground_truth.json")))
    stems = [(t["x"], t["y"], t["dbh_m"]) for t in gt["trees"]]
    return os.path.join(folder, "mapping_cloud.las"), stems, np.zeros(2)


def _standgen_stand(folder):
    """sylva.standgen: 150 stems per ha of DBH 0.2-0.8 m at random positions on its default
    12 % hillside, open ground (no saplings, shrubs or deadwood: paths exist around every
    tree). Seed 4 holds trunks 5 m from any other in each DBH bin of 0.2-0.8 m."""
    cfg = standgen.StandConfig(seed=4, size_x_m=40.0, size_y_m=40.0, trees_per_ha=150.0, clustering=0.0,
                               dbh_min_m=0.2, dbh_weibull_scale_m=0.35, dbh_max_m=0.8, saplings_per_ha=0.0,
                               shrubs_per_ha=0.0, stumps_per_ha=0.0, logs_per_ha=0.0, debris_per_ha=0.0,
                               herb_cover=0.0)
    stand = standgen.generate(cfg)
    stand.write(folder)
    with open(os.path.join(folder, "stems.csv")) as f:
        stems = [(float(r["x"]), float(r["y"]), float(r["dbh_m"])) for r in csv.DictReader(f)]
    return os.path.join(folder, "cloud.las"), stems, None


def _isolated(stems, lo, hi, margin_m=6.0):
    """Stems at least 5 m from every other one and `margin_m` inside the stand."""
    xy = np.array([(x, y) for x, y, _ in stems])
    out = []
    for i, (x, y, dbh) in enumerate(stems):
        d = np.hypot(xy[:, 0] - x, xy[:, 1] - y)
        d[i] = np.inf
        if d.min() >= 5.0 and np.all(np.array([x, y]) - lo >= margin_m) and np.all(hi - np.array([x, y]) >= margin_m):
            out.append((x, y, dbh))
    return out


@pytest.mark.parametrize("generator", ["sim", "standgen"])
def test_map_then_plan_reaches_trunks_of_every_harvest_size(tmp_path, generator):
    folder = str(tmp_path / generator)
    os.makedirs(folder)
    cloud, stems, _ = (_sim_stand if generator == "sim" else _standgen_stand)(folder)
    mapdir = os.path.join(folder, "map")
    assert cli.main(["map", cloud, "-o", mapdir, "--resolution", "0.1"]) == 0
    grid = load_planning_map(mapdir)
    # The stems stay in the cloud's coordinates, which `sylva plan` takes; the map's extent in them:
    lo = np.asarray(planning.map_to_source(grid, np.asarray(grid.min_corner, float)))
    hi = np.asarray(planning.map_to_source(grid, np.asarray(grid.max_corner, float)))
    trees = [t for t in _isolated(stems, lo, hi) if 0.2 <= t[2] <= 0.8]
    bins = {b: [t for t in trees if b[0] <= t[2] < b[1]] for b in BINS}
    assert sum(1 for v in bins.values() if v) >= 3, {b: len(v) for b, v in bins.items()}
    picked = [v[0] for v in bins.values() if v] + [v[1] for v in bins.values() if len(v) > 1]
    assert any(t[2] >= 0.6 for t in picked), picked
    planner = planning.HarvestPlanner(grid)  # only to choose a start 10 m off each tree
    results = []
    for k, (x, y, dbh) in enumerate(picked):
        side = 10.0 if x < 0.5 * (lo[0] + hi[0]) else -10.0
        found = planner.find_start(planning.source_to_map(grid, core.Pose2(x + side, y, 0.0 if side < 0 else np.pi)))
        assert found["found"], (x, y, found["check"])
        s = planning.map_to_source(grid, found["pose"])
        out = os.path.join(folder, "plan{}.json".format(k))
        rc = cli.main(["plan", "--map", mapdir, "--start", "{},{},{}".format(s.x, s.y, s.yaw_rad),
                       "--tree", "{},{}".format(x, y), "-o", out])
        r = json.load(open(out))
        results.append((round(dbh, 2), r["status"], r["message"]))
        assert rc == 0 and r["status"] == "success", (dbh, r["message"], r["approach_poses"])
        assert r["start_check"]["ok"]
        assert r["approach_poses"]["feasible"] > 0 and len(r["path"]) > 2
        reach = np.hypot(r["approach_pose"][0] - x, r["approach_pose"][1] - y)
        assert 3.0 <= reach <= 8.0
        assert r["planning_layers"]["drive_layer"] == "drive_occupancy" and r["planning_layers"]["trunks_checked"] > 0
    # The mission planner through the CLI: two of the trunks in one mission.
    out = os.path.join(folder, "mission.json")
    a, b = picked[0], picked[-1]
    rc = cli.main(["plan", "--map", mapdir, "--start", "{},{},{}".format(s.x, s.y, s.yaw_rad),
                   "--tree", "{},{}".format(a[0], a[1]), "--tree", "{},{}".format(b[0], b[1]), "-o", out])
    m = json.load(open(out))
    assert rc == 0 and len(m["legs"]) == 2 and not m["skipped"], m["skipped"]
    assert all(leg["status"] == "success" for leg in m["legs"])
