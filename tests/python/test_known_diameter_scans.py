"""fit_stem_with_known_diameter on the local maps the mission's detect_tree got (cropped to the
fit's patch, the standgen ones to 2 m about the seed): the machine's own scans of two trees
where a surface touches the fit and of two leaning stems of the independent stand model
(sylva.standgen).

Each file holds the points (local frame: origin at the base, z up), the seed (the tree list's
position in that frame), the viewpoint, the prior map's diameter and the simulator's true
stem axis in the same frame (off by the localization error, about 0.01 m)."""
import os

import numpy as np
import pytest

from sylva import perception

DATA = os.path.join(os.path.dirname(__file__), "data")
GRASP_HEIGHT_M = 1.0  # planning.ArmPlannerConfig's grasp_height_m
SEED_HEIGHT_M = 0.0  # the tree list's positions: the stand detection's axis at the ground


def _fixture(name):
    z = np.load(os.path.join(DATA, "known_diameter_" + name + ".npz"))
    return {k: z[k] for k in z.files}


def _true_centre(axis, z):
    k = int(np.clip(np.searchsorted(axis[:, 2], z), 1, len(axis) - 1))
    a, b = axis[k - 1], axis[k]
    return (a + (z - a[2]) / (b[2] - a[2]) * (b - a))[:2]


def _fit(d, points=None):
    pts = (d["points"] if points is None else points).astype(np.float64)
    return perception.fit_stem_with_known_diameter(pts, d["seed_xy"], SEED_HEIGHT_M, d["viewpoint_xy"],
                                                   float(d["diameter_m"]))


def _axis_error(d, f):
    return float(np.hypot(*(np.asarray(f.centre_at(GRASP_HEIGHT_M)) - _true_centre(d["true_axis"], f.ground_z_m +
                                                                                     GRASP_HEIGHT_M))))


def test_a_thin_stem_beside_a_thicker_neighbour_is_fitted_not_the_neighbours_surface():
    # Alley 0.1 trees/m^2, seed 5, t3: a 0.20 m stem 0.56 m from a 0.34 m one. The vote's
    # maximum is a 0.20 m circle against the neighbour's near surface (0.52 m off the axis);
    # the map position picks the target's own circle among the supported centres.
    d = _fixture("alley_0.1_seed5_t3")
    f = _fit(d)
    assert f.ok, f.why
    assert f.candidates > 1
    assert _axis_error(d, f) < 0.05


def test_without_the_targets_returns_the_fit_fails_instead_of_taking_the_neighbour():
    d = _fixture("alley_0.1_seed5_t3")
    c = _true_centre(d["true_axis"], 1.0)
    r = 0.5 * float(d["diameter_m"])
    pts = d["points"][np.hypot(d["points"][:, 0] - c[0], d["points"][:, 1] - c[1]) > r + 0.08]
    f = _fit(d, pts)
    assert not f.ok
    assert "from the expected stem" in f.why and "another stem" in f.why, f.why


def test_a_bush_touching_the_stem_leaves_the_grasp_within_a_tenth_of_a_metre():
    # Unstructured 0.05 trees/m^2, seed 5, t1: a bush reaches the 0.30 m stem on one side and
    # pulls the fit towards it (0.07-0.08 m off at the grasp height); within the mission's
    # 0.1 m, not at the localization's 0.01-0.02 m. A guard, not the test of a fix: the
    # previous fit passed it too (0.081 m); the pull is open (docs/perception.md).
    d = _fixture("unstructured_0.05_seed5_t1")
    f = _fit(d)
    assert f.ok, f.why
    assert _axis_error(d, f) < 0.1
    assert f.shadowed_points < 0.05 * f.inliers


def test_bad_config_is_refused():
    d = _fixture("alley_0.1_seed5_t3")
    c = perception.KnownDiameterStemConfig()
    c.max_offset_m = -1.0
    with pytest.raises(ValueError, match="max_offset_m"):
        perception.fit_stem_with_known_diameter(d["points"].astype(np.float64), d["seed_xy"], SEED_HEIGHT_M,
                                                d["viewpoint_xy"],
                                                float(d["diameter_m"]), c)


def test_a_leaning_stem_is_compared_with_its_map_position_at_the_ground():
    # Standgen seed 2, t3: a stem leaning 18.9 deg (map DBH 0.393 m, true 0.347 m). The tree
    # list's position is the stem detection's axis at the ground, 0.03 m from the true base;
    # at mid-band (1.55 m) the axis lies 0.53 m from it, and above 1.7 m its far side left a
    # search disc about the position: the fit refused the stem's own circle and took one
    # near the map position, 0.33 m off the true axis at the grasp height.
    d = _fixture("standgen_seed2_t3")
    f = _fit(d)
    assert f.ok, f.why
    assert _axis_error(d, f) < 0.05


def test_a_slightly_leaning_stem_is_not_outweighed_by_a_circle_at_its_map_position():
    # Standgen seed 1, t5 (tree 60, DBH 0.251 m, map 0.253 m): leaning 5 deg, the axis at
    # mid-band 0.14 m from the map position, where the prior weighed the stem's own circle
    # down and a circle 0.2 m off the true axis won.
    d = _fixture("standgen_seed1_t5")
    f = _fit(d)
    assert f.ok, f.why
    assert _axis_error(d, f) < 0.05
