"""One reader of the parameters a map was made with (sylva.mapping_job.map_parameters), for
``sylva plan`` and the console alike, on the two folders a user has: the output of ``sylva
demo`` (map_summary.json beside the mission's summary.json) and of ``sylva map``
(summary.json). Both made with --config (a 0.2 m traversability patch, the default 0.3 m)."""
import json
import os
import subprocess
import sys

import pytest

from sylva import mapping
from sylva.mapping_job import map_parameters, map_traversability, read_map_summary


def _sylva(*args):
    return subprocess.run([sys.executable, "-m", "sylva", *args], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    base = tmp_path_factory.mktemp("map_parameters")
    config = base / "small_patch.yaml"
    config.write_text("traversability:\n  patch_radius_m: 0.2\n")
    demo = str(base / "demo")
    r = _sylva("demo", "-o", demo, "--map-only", "--size", "16", "--resolution", "0.2", "--config", str(config),
               "--quiet")
    assert r.returncode == 0, r.stderr
    mapped = str(base / "map")
    r = _sylva("map", os.path.join(demo, "mapping_cloud.las"), "-o", mapped, "--resolution", "0.2", "--config",
               str(config), "--quiet")
    assert r.returncode == 0, r.stderr
    assert mapping.TraversabilityConfig().patch_radius_m == pytest.approx(0.3)
    return {"demo": demo, "map": mapped}


@pytest.mark.parametrize("which, summary", [("demo", "map_summary.json"), ("map", "summary.json")])
def test_plan_and_the_console_read_the_parameters_the_map_was_made_with(folders, which, summary, tmp_path):
    from sylva.console.stand import Stand

    folder = folders[which]
    config, where = map_parameters(folder)
    assert config.traversability.patch_radius_m == pytest.approx(0.2) and where.endswith(summary), where
    assert read_map_summary(folder)[1] == os.path.join(folder, summary)
    # sylva plan's reader (the demo folder's summary.json is the mission's: it used to give the defaults)
    assert map_traversability(folder)[0].patch_radius_m == pytest.approx(0.2)
    out = str(tmp_path / "plan.json")
    r = _sylva("plan", "--map", folder, "--start", "4,4,0", "--tree", "10,10", "-o", out, "--time-budget", "0.5")
    assert "Traceback" not in r.stderr, r.stderr
    with open(out) as f:
        assert json.load(f)["planning_layers"]["traversability_from"].endswith(summary)
    # the console's, on the same folder
    stand = Stand(folder, cloud=os.path.join(folders["demo"], "mapping_cloud.las"), progress=False)
    assert stand.pipeline_config.to_yaml() == config.to_yaml()
    assert stand.mission_config().layers.traversability.patch_radius_m == pytest.approx(0.2)


def test_a_summary_that_is_not_json_is_named(tmp_path):
    (tmp_path / "map_summary.json").write_text("{not json")
    with pytest.raises(ValueError, match="map_summary.json: not JSON"):
        map_parameters(str(tmp_path))
    (tmp_path / "map_summary.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="map_summary.json: not a JSON object"):
        map_traversability(str(tmp_path))


def test_a_map_file_or_a_folder_without_a_summary_gives_the_defaults_and_says_so(tmp_path):
    assert map_parameters(str(tmp_path))[0] is None
    traversability, said = map_traversability(str(tmp_path / "map.sylvamap"))
    assert traversability.patch_radius_m == pytest.approx(0.3) and said.startswith("defaults")
