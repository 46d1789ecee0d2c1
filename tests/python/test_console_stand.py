"""The stand the console opens (sylva.console.stand.Stand). Its detected trees of a map folder's
cloud: detected as ``sylva detect`` detects the cloud, with its warnings, and cached in
console_trees.json keyed on the cloud's bytes and the detection's parameters, so a changed
cloud or other parameters are detected again and an unchanged one is not; ``sylva console
--cloud`` maps a changed cloud again (on real scans, data sylva did not make). Its start on a
simulated stand: the demo's."""
import json
import math
import os
import shutil

import numpy as np
import pytest

from sylva import io
from sylva.cli import main
from sylva.console import stand as console_stand
from sylva.console.stand import MAP_FILE, TREES_FILE, WORLD_FILE, Stand

REAL = os.environ.get("SYLVA_REAL_DATA_DIR") or os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared",
                                                             "data", "real")


def real(name):
    path = os.path.join(REAL, name)
    if not os.path.isfile(path):
        pytest.skip("the real scans are not in {} (set SYLVA_REAL_DATA_DIR)".format(REAL))
    return path


def mapped(tmp_path, name):
    """A copy of the real scan `name` in tmp_path (the test may change it) and its map folder
    (``sylva map``)."""
    cloud = str(tmp_path / name)
    shutil.copyfile(real(name), cloud)
    folder = str(tmp_path / "map")
    assert main(["map", cloud, "-o", folder]) == 0
    return cloud, folder


def cache(folder):
    with open(os.path.join(folder, TREES_FILE)) as f:
        return json.load(f)


def test_the_cache_is_reused_only_for_the_same_cloud_bytes_and_parameters(tmp_path):
    cloud, folder = mapped(tmp_path, "treels_pine_plot.las")
    first = Stand(folder, cloud=cloud, progress=False)
    assert not first.trees_from_cache and len(first.trees) >= 8
    assert first.trees_warnings == []  # a plausible detection says nothing
    assert cache(folder)["cloud"]["sha256"] and cache(folder)["key"]["method"] == console_stand.FILE_DETECTION
    again = Stand(folder, cloud=cloud, progress=False)
    assert again.trees_from_cache and again.trees == first.trees
    # A touched file with the same bytes holds the same trees.
    os.utime(cloud, ns=(1, 1))
    assert Stand(folder, cloud=cloud, progress=False).trees_from_cache
    # The same path, other bytes (the western half of the plot): detected again.
    c = io.read_point_cloud(cloud)
    xyz = np.asarray(c.xyz)
    half = xyz[:, 0] < np.median(xyz[:, 0])
    io.write_point_cloud(cloud, c.select_mask(half))
    changed = Stand(folder, cloud=cloud, progress=False)
    assert not changed.trees_from_cache
    assert 0 < len(changed.trees) < len(first.trees)
    assert Stand(folder, cloud=cloud, progress=False).trees == changed.trees
    # A cache made with other parameters (another version's defaults): detected again.
    data = cache(folder)
    data["key"]["detector_defaults"] = data["key"]["detector_defaults"].replace("min_height_above_ground_m: 0.5",
                                                                                "min_height_above_ground_m: 0.8")
    assert data["key"] != cache(folder)["key"]
    with open(os.path.join(folder, TREES_FILE), "w") as f:
        json.dump(data, f)
    assert not Stand(folder, cloud=cloud, progress=False).trees_from_cache
    # An unreadable cache is detected again when there is a cloud, and an OSError naming it
    # when there is none.
    with open(os.path.join(folder, TREES_FILE), "w") as f:
        f.write('{"trees": [')
    assert not Stand(folder, cloud=cloud, progress=False).trees_from_cache
    with open(os.path.join(folder, TREES_FILE), "w") as f:
        f.write("[1, 2]")
    with pytest.raises(OSError, match=r"console_trees.json: not a JSON object with a 'trees' list; give --cloud"):
        Stand(folder, progress=False)


def test_without_a_cloud_the_cache_says_when_its_cloud_changed(tmp_path):
    cloud, folder = mapped(tmp_path, "treels_pine_plot.las")
    detected = Stand(folder, cloud=cloud, progress=False)
    quiet = Stand(folder, progress=False)  # `sylva console --map DIR`: no cloud to check with
    assert quiet.trees_from_cache and quiet.trees == detected.trees and quiet.trees_warnings == []
    c = io.read_point_cloud(cloud)
    io.write_point_cloud(cloud, c.select_mask(np.arange(len(np.asarray(c.xyz))) % 2 == 0))
    stale = Stand(folder, progress=False)
    assert stale.trees == detected.trees
    assert len(stale.trees_warnings) == 1 and cloud in stale.trees_warnings[0]
    assert "give --cloud {} to detect them again".format(cloud) in stale.trees_warnings[0]
    assert stale.info()["trees_warnings"] == stale.trees_warnings


def test_a_detection_that_finds_nothing_says_why(tmp_path):
    # An airborne scan: the crowns hide the trunks. `sylva detect`'s warnings reach the console
    # (Stand.info(), GET /api/stand and /api/trees, the page) and survive the cache.
    cloud, folder = mapped(tmp_path, "lidr_topography.las")
    s = Stand(folder, cloud=cloud, progress=False)
    assert any("airborne" in w for w in s.trees_warnings), s.trees_warnings
    assert any(w.startswith("found {} trees".format(len(s.trees))) for w in s.trees_warnings), s.trees_warnings
    assert s.info()["trees_warnings"] == s.trees_warnings
    cached = Stand(folder, cloud=cloud, progress=False)
    assert cached.trees_from_cache and cached.trees_warnings == s.trees_warnings


#: Python's opens of a file while a test counts them (an audit hook, added once per process).
_OPENS = {}


def _count_opens(event, args):
    if event == "open" and args and isinstance(args[0], str) and args[0] in _OPENS:
        _OPENS[args[0]] += 1


def opens_of(path):
    """Counts from now on how often Python opens `path` (the cloud's reads for its hash: the
    mapping and the detection read it in C++); returns a function giving the count so far."""
    import sys

    if not getattr(opens_of, "hooked", False):
        sys.addaudithook(_count_opens)
        opens_of.hooked = True
    _OPENS[path] = 0
    return lambda: _OPENS[path]


def console_on(folder, cloud, resolution=None):
    """`sylva console --map folder --cloud cloud [--resolution r]` up to its server: (the
    stand, the map's mtime_ns)."""
    import argparse

    from sylva.commands.console import open_console

    args = argparse.Namespace(map=folder, cloud=cloud, trees=None, machine="sim", planning_time=1.0, seed=1,
                              resolution=resolution)
    console = open_console(args)
    return console.stand, os.stat(os.path.join(folder, MAP_FILE)).st_mtime_ns


def test_the_console_maps_a_changed_cloud_again(tmp_path):
    # `sylva console --cloud CLOUD --map DIR` maps the cloud once; it maps it again when its
    # bytes or the --resolution asked for changed, and then detects its trees again too. Each
    # start reads the cloud for its hash once, for the map and the trees alike.
    from sylva.console.stand import MAP_SOURCE_FILE

    cloud = str(tmp_path / "plot.las")
    shutil.copyfile(real("treels_pine_plot.las"), cloud)
    folder = str(tmp_path / "map")

    def run(resolution=None):
        reads = opens_of(os.path.abspath(cloud))
        out = console_on(folder, cloud, resolution)
        assert reads() == 1
        return out

    first, made = run()
    assert os.path.isfile(os.path.join(folder, MAP_SOURCE_FILE)) and not first.trees_from_cache
    again, kept = run()
    assert kept == made and again.trees_from_cache
    c = io.read_point_cloud(cloud)
    xyz = np.asarray(c.xyz)
    io.write_point_cloud(cloud, c.select_mask(xyz[:, 1] < np.median(xyz[:, 1])))
    changed, remade = run()
    assert remade != made and not changed.trees_from_cache
    assert changed.base_grid.cells_y < first.base_grid.cells_y  # the map of the southern half
    coarse, _ = run(0.5)
    assert coarse.base_grid.resolution == pytest.approx(0.5)


def test_a_map_the_console_did_not_make_is_kept_only_for_its_own_cloud(tmp_path, capsys):
    # A folder `sylva map` wrote (no console_map_source.json): `sylva console --map DIR --cloud
    # OTHER` maps OTHER into it and says why, instead of putting OTHER's trees on the old map;
    # for the cloud it was made from it is kept, unless that cloud changed since or another
    # --resolution is asked for, or the folder does not say which cloud it was made from.
    from sylva import mapping
    from sylva.console.stand import MAP_SOURCE_FILE

    plot, folder = mapped(tmp_path, "treels_pine_plot.las")
    c = io.read_point_cloud(plot)
    south = str(tmp_path / "south.las")
    io.write_point_cloud(south, c.select_mask(np.asarray(c.xyz)[:, 1] < np.median(np.asarray(c.xyz)[:, 1])))
    capsys.readouterr()

    kept, made = console_on(folder, plot)
    assert "mapping" not in capsys.readouterr().err
    assert kept.base_grid.cells_y > 0 and not os.path.isfile(os.path.join(folder, MAP_SOURCE_FILE))
    assert console_on(folder, plot)[1] == made

    other, remade = console_on(folder, south)
    said = capsys.readouterr().err
    assert remade != made
    assert "the folder's map was made from {} (its summary.json), not from {}".format(plot, south) in said
    assert main(["map", south, "-o", str(tmp_path / "south_map")]) == 0
    alone = mapping.load_map(str(tmp_path / "south_map" / MAP_FILE))
    assert (other.base_grid.cells_x, other.base_grid.cells_y) == (alone.cells_x, alone.cells_y)
    assert other.base_grid.cells_y < kept.base_grid.cells_y
    assert list(other.base_grid.min_corner) == list(alone.min_corner)
    # The southern trees, on the southern map.
    assert max(t["y"] for t in other.trees) < other.base_grid.max_corner[1] < max(t["y"] for t in kept.trees)

    # Judged by the bytes its summary records, not by the cloud's mtime: the cloud touched
    # after the map was made keeps it; a copy of the cloud elsewhere too.
    (tmp_path / "again").mkdir()
    plot2, folder2 = mapped(tmp_path / "again", "treels_pine_plot.las")
    capsys.readouterr()
    future = os.stat(os.path.join(folder2, MAP_FILE)).st_mtime_ns + 10 ** 9
    os.utime(plot2, ns=(future, future))
    touched, made2 = console_on(folder2, plot2)
    assert "mapping" not in capsys.readouterr().err and not os.path.isfile(os.path.join(folder2, MAP_SOURCE_FILE))
    copy = str(tmp_path / "copy.las")
    shutil.copyfile(plot2, copy)
    assert console_on(folder2, copy)[1] == made2 and "mapping" not in capsys.readouterr().err
    # Its bytes changed, the mtime set back to before the map: made again.
    io.write_point_cloud(plot2, c.select_mask(np.arange(len(np.asarray(c.xyz))) % 2 == 0))
    past = os.stat(os.path.join(folder2, MAP_FILE)).st_mtime_ns - 10 ** 9
    os.utime(plot2, ns=(past, past))
    console_on(folder2, plot2)
    assert "{} changed after the folder's map was made (its bytes are not the ones summary.json records)".format(
        plot2) in capsys.readouterr().err
    # A summary that does not record its source's bytes: made again, saying so.
    os.remove(os.path.join(folder2, MAP_SOURCE_FILE))
    with open(os.path.join(folder2, "summary.json")) as f:
        summary = json.load(f)
    assert summary["source_bytes"] == {k: v for k, v in console_stand.cloud_record(plot2).items()
                                       if k in ("size", "sha256")}
    summary.pop("source_bytes")
    with open(os.path.join(folder2, "summary.json"), "w") as f:
        json.dump(summary, f)
    console_on(folder2, plot2)
    assert "its summary.json does not record the bytes of the cloud it was made from" in capsys.readouterr().err
    # Another --resolution than the map's cells (a map the console made is judged by its record).
    os.remove(os.path.join(folder2, MAP_SOURCE_FILE))
    assert console_on(folder2, plot2, 0.1)[0].trees_from_cache  # the map's own cells: kept
    assert "mapping" not in capsys.readouterr().err
    coarse, _ = console_on(folder2, plot2, 0.5)
    assert "the folder's map has 0.1 m cells, not --resolution 0.5" in capsys.readouterr().err
    assert coarse.base_grid.resolution == pytest.approx(0.5)
    # No record and no summary naming a source: made again.
    os.remove(os.path.join(folder2, MAP_SOURCE_FILE))
    os.remove(os.path.join(folder2, "summary.json"))
    console_on(folder2, plot2, 0.5)
    assert "the folder does not say which cloud its map was made from" in capsys.readouterr().err


def pocket_folder(tmp_path):
    """A stand folder of the pocket stand (pocket_stand): world.yaml, the map (trunks 3 m high
    in the elevation, from which the console recomputes traversability and occupancy) and the
    trees to harvest in console_trees.json."""
    from sylva import mapping

    from pocket_stand import pocket_stand

    folder = str(tmp_path / "ring")
    os.makedirs(folder)
    c, g, trees, stem = pocket_stand()
    c.save(os.path.join(folder, WORLD_FILE))
    g.set("elevation", np.where(stem > 0, 3.0, 0.0).astype(np.float32))
    mapping.save_map(g, os.path.join(folder, MAP_FILE))
    with open(os.path.join(folder, TREES_FILE), "w") as f:
        json.dump({"trees": [{"id": "d{}".format(i + 1), "x": x, "y": y, "dbh_m": 0.4, "score": 1.0, "snag": False}
                             for i, (x, y) in enumerate(trees)]}, f)
    return folder


def test_a_simulated_stand_starts_where_the_demo_starts(tmp_path):
    # A ring of trunks 7 m around the uniform stand's centre (the layout's preferred start) and
    # the trees outside it: the pose nearest the centre is valid but reaches no tree, so the
    # demo (demo_mission.choose_start_and_select) starts from the stand's edge, and so does
    # the console, whose selection is then the demo's.
    from sylva import demo_mission as dm

    s = Stand(pocket_folder(tmp_path), progress=False)
    pocket = dm.choose_start(s.world, s.grid)  # the start nearest the centre alone
    assert pocket["found"] and np.hypot(pocket["pose"].x - 20, pocket["pose"].y - 20) < 6.5
    found, targets, _ = dm.choose_start_and_select(s.world, s.grid, [
        {"x": t["x"], "y": t["y"], "dbh_m": t["dbh_m"], "score": t["score"], "snag": False} for t in s.trees])
    assert found["from_stand_edge"] and len(targets) >= 2
    assert s.start_pose == pytest.approx([found["pose"].x, found["pose"].y, found["pose"].yaw_rad])
    assert np.hypot(s.start_pose[0] - 20, s.start_pose[1] - 20) > 7.5
    assert len(s.demo_selection(2)) == 2


def test_the_consoles_mission_starts_where_the_console_plans_from(tmp_path):
    # The mission process puts the machine at the console's start pose: the stand's (on the
    # pocket stand, found from the stand's edge; the mission's own default would be the pocket
    # nearest the centre) and, after the operator's set_start, the operator's.
    import time

    from sylva import demo_mission as dm
    from sylva.console.service import Console

    console = Console(Stand(pocket_folder(tmp_path), progress=False), localization="machine", planning_time_s=1.0)
    try:
        def first_pose():
            # The machine's first sample of its driven path (the mission's first cycle, in
            # machine time: however late the published state is read, the machine may have
            # driven on by then); then the run is aborted, or has ended by itself.
            run = console.start_mission(tree_ids=[console.stand.trees[0]["id"]])
            t_end = time.monotonic() + 120
            while time.monotonic() < t_end:
                snap = console.mission.snapshot()
                assert snap["error"] is None, snap["error"]
                pose = snap["path"][0][1:3] if snap["path"] else None
                if pose is not None:
                    try:
                        console.mission_command("abort")
                    except ValueError:  # the run ended by itself meanwhile
                        pass
                    while console.mission.active and time.monotonic() < t_end:
                        time.sleep(0.2)
                    return pose
                time.sleep(0.1)
            raise AssertionError("mission run {} published no state in 120 s".format(run["run"]))

        def near(pose, xy):  # the simulated machine settles a little in its first cycle
            return np.hypot(pose[0] - xy[0], pose[1] - xy[1]) < 0.3

        console.add_tree(console.stand.trees[0]["id"])
        edge = list(console.stand.start_pose)
        pocket = dm.choose_start(console.stand.world, console.stand.grid)["pose"]  # run_mission's own default
        assert np.hypot(edge[0] - pocket.x, edge[1] - pocket.y) > 5.0
        assert near(first_pose(), edge)
        # The operator's start: clear of the ring and of the simulated world's trunks (the
        # simulator moves a machine placed on one).
        console.set_start(36.0, 30.0, math.pi)
        assert near(first_pose(), (36.0, 30.0))
    finally:
        console.close()


def test_a_map_without_a_simulated_stand_starts_where_the_library_finds_a_start(tmp_path):
    # The pocket stand's map without its world.yaml (as a real scan's map folder): the start is
    # the library's search (sylva.mission.find_start_and_targets from the map's centre, as
    # `sylva plan --search-start`), so the console does not plan from the pocket in the ring,
    # from which no tree is reachable, but from the map's edge, and it reaches a tree.
    from sylva import core, mission
    from sylva import demo_mission as dm

    folder = pocket_folder(tmp_path)
    os.remove(os.path.join(folder, WORLD_FILE))
    s = Stand(folder, progress=False)
    assert s.world is None
    assert np.hypot(s.start_pose[0] - 20, s.start_pose[1] - 20) > 7.5
    sc = mission.TargetSelectionConfig()
    sc.count = 1
    reached = mission.select_reachable_targets(dm.harvest_planner(s.grid), core.Pose2(*s.start_pose), s.trees, sc)
    assert len(reached["selected"]) == 1, reached["message"]


def test_the_consoles_planning_erodes_by_the_traversability_parameters_the_map_was_made_with(tmp_path):
    # A folder `sylva map --config` wrote with a smaller patch than the defaults: the console's
    # Plan, its start search and its mission (the spec's map parameters) build the planning
    # layers with that patch, as `sylva plan` does on the same folder
    # (mapping_job.map_traversability), not with the defaults.
    from sylva import mapping
    from sylva.console.service import Console
    from sylva.mapping_job import map_traversability

    cloud = real("treels_pine_plot.las")
    yaml_path = tmp_path / "small_patch.yaml"
    yaml_path.write_text("traversability:\n  patch_radius_m: 0.2\n")
    folder = str(tmp_path / "map")
    assert main(["map", cloud, "-o", folder, "--config", str(yaml_path), "--quiet"]) == 0
    assert mapping.TraversabilityConfig().patch_radius_m == pytest.approx(0.3)
    assert map_traversability(folder)[0].patch_radius_m == pytest.approx(0.2)
    console = Console(Stand(folder, cloud=cloud, progress=False))
    config = console._mission_config()
    assert config.layers.traversability.patch_radius_m == pytest.approx(0.2)
    assert config.harvest_planner().layers.traversability.patch_radius_m == pytest.approx(0.2)
    assert console.stand.mission_config().layers.traversability.patch_radius_m == pytest.approx(0.2)
    parameters = mapping.MapPipelineConfig.from_yaml(console.stand.pipeline_config.to_yaml())
    assert parameters.traversability.patch_radius_m == pytest.approx(0.2)  # what the mission spec carries
