"""Shared setup of the mission scenario tests: a small forest-alley stand (30 x 30 m, the
paper's density), its map from the simulated handheld walk, and the targets at the alley
edge, all seeded (the same stand every run)."""
import functools

from sylva import demo_mission as dm

SEED = 3


@functools.lru_cache(maxsize=None)
def stand(count=2):
    world = dm.make_world(seed=SEED, trees_per_m2=0.14, layout="alley", size_m=30.0, clutter="low")
    maps, walk = dm.map_world(world, seed=SEED, resolution_m=0.2)
    detections = dm.detect_trees(walk.cloud)
    dm.add_detected_stems(maps.map, detections)
    _, targets, _ = dm.choose_start_and_targets(world, maps.map, detections, count=count)
    assert len(targets) == count, "the seeded stand must give {} targets, got {}".format(count, targets)
    return world, maps.map, targets


def events_of(result, task=None, event=None, tree=None):
    return [e for e in result["events"] if (task is None or e["task"] == task) and
            (event is None or e["event"] == event) and (tree is None or e["tree"] == tree)]
