"""fit_stem_with_known_diameter on the labelled real plots (data sylva did not generate): each
scored live stem seen from 4 sides at 5 m, the way the machine sees a target.

The view keeps one return per 0.2 x 0.4 deg bin (azimuth x elevation) from a sensor 3 m above
the stem's ground, the nearest: a one-sided cloud of real bark, real neighbours and real
understory from the published multi-view scans. Seed at the labelled centre (at 1.3 m; also 0.1 m
off it), diameter the labelled DBH; the fitted centre at 1.3 m must be the labelled stem's, not
a neighbour's."""
import os

import numpy as np
import pytest

from sylva import perception
from sylva.evaluation.cases import _read_cloud, read_reference_stems

REAL = os.environ.get("SYLVA_REAL_DATA_DIR") or os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared",
                                                              "data", "real")
LABEL_HEIGHT_M = 1.3  # the labels' centres: the stem section at 1.3 m above the local ground (README)


def _one_sided_view(xyz, sensor):
    d = xyz - sensor
    rng = np.linalg.norm(d, axis=1)
    keep = (rng > 0.5) & (rng < 9.0)
    d, rng, pts = d[keep], rng[keep], xyz[keep]
    az = np.floor(np.degrees(np.arctan2(d[:, 1], d[:, 0])) / 0.2).astype(np.int64)
    el = np.floor(np.degrees(np.arcsin(d[:, 2] / rng)) / 0.4).astype(np.int64)
    key = az * 100000 + el
    order = np.lexsort((rng, key))
    first = np.r_[True, key[order][1:] != key[order][:-1]]
    return pts[order[first]]


# The pine plot (stems 1-2 m apart) also with the seed 0.1 m off the labelled centre, 45 deg
# from each view (the mission's worst map-to-machine error, the localization's 0.1 m), and
# with the centre given as the axis at the ground, as the mission's tree list is: the widest
# search disc, which a leaning stem's band needs, holds the neighbours at crown height (the
# plantation's pines lean less than the labels' 5.7 deg: the base is within 0.13 m).
@pytest.mark.parametrize("plot,seed_off_m,seed_height_m", [("treels_pine_plot", 0.0, LABEL_HEIGHT_M),
                                                           ("spanner_mls_sparse", 0.0, LABEL_HEIGHT_M),
                                                           ("treels_pine_plot", 0.1, LABEL_HEIGHT_M),
                                                           ("treels_pine_plot", 0.0, 0.0)])
def test_every_labelled_stem_is_fitted_from_each_side_on_its_own_axis(plot, seed_off_m, seed_height_m):
    las = os.path.join(REAL, plot + ".las")
    if not os.path.exists(las):
        pytest.skip("the real scans are not in {} (set SYLVA_REAL_DATA_DIR)".format(REAL))
    xyz, _ = _read_cloud(las)
    stems = read_reference_stems(os.path.join(REAL, "reference", plot + "_stems.csv"))
    errors, failed = [], []
    for i in np.flatnonzero(stems["scored"] & ~stems["snag"]):
        c = np.array([stems["x"][i], stems["y"][i]])
        near = xyz[np.hypot(xyz[:, 0] - c[0], xyz[:, 1] - c[1]) < 8.0]
        ground = np.percentile(near[np.hypot(near[:, 0] - c[0], near[:, 1] - c[1]) < 1.5][:, 2], 2)
        for az in np.radians([0.0, 90.0, 180.0, 270.0]):
            vp = c + 5.0 * np.array([np.cos(az), np.sin(az)])
            view = _one_sided_view(near, np.array([vp[0], vp[1], ground + 3.0]))
            seed = c + seed_off_m * np.array([np.cos(az + np.pi / 4), np.sin(az + np.pi / 4)])
            f = perception.fit_stem_with_known_diameter(view, seed, seed_height_m, vp, float(stems["dbh_m"][i]))
            if not f.ok:
                failed.append((int(i), f.why))
                continue
            errors.append(float(np.hypot(*(np.asarray(f.centre_at(LABEL_HEIGHT_M)) - c))))
    assert not failed, failed
    # Labelled by eye on 1.0-1.6 m slices: a few cm; a neighbour's surface is 0.2 m or more.
    assert max(errors) < 0.1, sorted(errors)[-5:]
