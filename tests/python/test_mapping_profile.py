"""The cloud profile and the mapping parameters chosen from it (profile_and_map, `sylva map`)."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import sylva
from sylva import mapping

REAL = os.environ.get("SYLVA_REAL_DATA_DIR") or os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared",
                                                                "data", "real")
ALS = os.path.join(REAL, "lidr_topography.las")


def airborne_cloud(size=120.0, pulses_per_m2=0.8, seed=0):
    """Sparse returns of a sloped ground under a crown layer 10-20 m up."""
    rng = np.random.default_rng(seed)
    n = int(size * size * pulses_per_m2)
    xy = rng.uniform(0.0, size, size=(n, 2))
    ground = 0.2 * xy[:, 0] + 500.0
    crown = rng.uniform(0.0, 1.0, n) < 0.5
    z = np.where(crown, ground + rng.uniform(10.0, 20.0, n), ground + rng.normal(0.0, 0.02, n))
    return sylva.core.PointCloud(np.column_stack([xy, z]))


def test_profile_of_an_airborne_cloud_and_its_parameters():
    profile = mapping.profile_cloud(airborne_cloud())
    assert profile.geometry == mapping.SensorGeometry.AIRBORNE
    assert profile.points_per_m2 == pytest.approx(0.8, rel=0.15)
    assert profile.ground_points_per_m2 == pytest.approx(0.4, rel=0.3)
    d = profile.to_dict()
    assert d["geometry"] == "airborne" and d["evidence"]
    setup = mapping.map_config_for(profile)
    assert setup.sensor == "als" and setup.config.elevation.resolution_m == 1.0
    assert setup.config.elevation.min_points_per_cell == 1
    forced = mapping.map_config_for(profile, mapping.MapSetupRequest("mls", 0.2))
    assert forced.sensor == "mls" and not forced.sensor_from_profile
    assert forced.config.elevation.resolution_m == 0.2
    with pytest.raises(ValueError, match="sensor"):
        mapping.MapSetupRequest("lidar", 0.0)


def test_profile_and_map_gives_a_full_map_where_the_defaults_give_none():
    cloud = airborne_cloud()
    config = mapping.MapPipelineConfig()
    config.elevation.resolution_m = 1.0
    plain = mapping.MapPipeline(config).run(cloud)
    assert plain.elevation.cells_with_data < 0.1 * plain.elevation.cells_with_points
    assert any("outlier filter removed" in w for w in plain.warnings)
    profiled = mapping.profile_and_map(cloud)
    assert not profiled.result.warnings
    assert profiled.result.elevation.cells_with_data > 0.9 * profiled.result.elevation.cells_with_points
    request = mapping.ProfileAndMapRequest()
    request.config_yaml = "elevation:\n  outlier_removal: radius\n  outlier_radius_m: 0.2\n"
    overridden = mapping.profile_and_map(cloud, request)
    assert overridden.setup.config.elevation.outlier_removal == "radius"
    assert overridden.result.warnings  # the user's radius empties the map again, and it says so


def test_profile_of_a_file_and_bad_input(tmp_path):
    path = str(tmp_path / "als.las")
    sylva.io.write_point_cloud(path, airborne_cloud())
    assert mapping.profile_cloud_file(path).geometry == mapping.SensorGeometry.AIRBORNE
    with pytest.raises(OSError):
        mapping.profile_cloud_file(str(tmp_path / "missing.las"))
    with pytest.raises(ValueError):
        mapping.profile_cloud(sylva.core.PointCloud(np.zeros((0, 3))))


def test_sylva_map_prints_and_records_what_it_chose(tmp_path):
    path = str(tmp_path / "als.las")
    sylva.io.write_point_cloud(path, airborne_cloud())
    out = tmp_path / "maps"
    proc = subprocess.run([sys.executable, "-m", "sylva", "map", path, "-o", str(out), "--quiet"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "profile:" in proc.stderr and "chosen:" in proc.stderr and "airborne" in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["setup"]["sensor"] == "als" and summary["setup"]["choices"]
    assert summary["profile"]["geometry"] == "airborne"
    assert summary["warnings"] == []
    assert summary["map"]["resolution_m"] == 1.0
    assert summary["cells"]["with_elevation"] > 0.9 * summary["cells"]["with_points"]
    # A config that empties the map: the warning names the cause, on stderr and in the summary.
    cfg = tmp_path / "strict.yaml"
    cfg.write_text("elevation:\n  outlier_removal: radius\n  outlier_radius_m: 0.2\n")
    proc = subprocess.run([sys.executable, "-m", "sylva", "map", path, "-o", str(out), "--quiet", "--config", str(cfg)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "warning:" in proc.stderr and "outlier filter removed" in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["warnings"] and "outlier filter removed" in summary["warnings"][0]
    proc = subprocess.run([sys.executable, "-m", "sylva", "map", path, "-o", str(out), "--sensor", "radar"],
                          capture_output=True, text=True)
    assert proc.returncode != 0 and "radar" in proc.stderr


@pytest.mark.skipif(not os.path.isfile(ALS), reason="shared real data (../shared/data/real) not present")
def test_shared_airborne_file_is_mapped_with_the_defaults(tmp_path):
    profiled = mapping.profile_and_map_file(ALS)
    assert profiled.setup.sensor == "als"
    er = profiled.result.elevation
    assert not profiled.result.warnings
    assert er.cells_with_data > 0.95 * er.cells_with_points


def obstacle_share_of_known_ground(grid):
    """Obstacles among the cells with an elevation (cells without data, a lake, are obstacles
    by the unknown policy and say nothing of the terrain)."""
    known = np.isfinite(np.asarray(grid["elevation"]))
    return float(np.mean(np.asarray(grid["occupancy"])[known] > 0.5))


@pytest.mark.skipif(not os.path.isfile(ALS), reason="shared real data (../shared/data/real) not present")
def test_an_airborne_map_of_forest_terrain_is_mostly_free():
    # The morphological ground filter takes shrub and crown returns out of the ground, so the
    # traversability sees the terrain's slope and steps, not the vegetation's.
    profiled = mapping.profile_and_map_file(ALS)
    assert profiled.setup.config.elevation.ground_filter == "smrf"
    assert any("ground_filter = smrf" in c for c in profiled.setup.choices)
    assert obstacle_share_of_known_ground(profiled.result.map) < 0.4
    # The ground-based repair on the same file keeps the vegetation: mostly obstacle.
    request = mapping.ProfileAndMapRequest()
    request.config_yaml = "elevation:\n  ground_filter: envelope\n"
    envelope = mapping.profile_and_map_file(ALS, request)
    assert obstacle_share_of_known_ground(envelope.result.map) > 0.6


@pytest.mark.skipif(not os.path.isfile(ALS), reason="shared real data (../shared/data/real) not present")
def test_a_warning_does_not_advise_the_sensor_already_in_effect(tmp_path):
    out = tmp_path / "fine"
    proc = subprocess.run([sys.executable, "-m", "sylva", "map", ALS, "-o", str(out), "--quiet", "--sensor", "als",
                           "--resolution", "0.2"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["warnings"], "0.2 m cells on a 1 point/m^2 cloud are mostly empty: the map must say so"
    assert not any("--sensor als" in w for w in summary["warnings"]), summary["warnings"]
    assert any(": use --resolution" in w for w in summary["warnings"]), summary["warnings"]
    assert "--sensor als" not in proc.stderr
    # Mapped as ground-based, the same warning does advise it.
    proc = subprocess.run([sys.executable, "-m", "sylva", "map", ALS, "-o", str(tmp_path / "mls"), "--quiet",
                           "--sensor", "mls", "--resolution", "0.2"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "use --sensor als" in proc.stderr
