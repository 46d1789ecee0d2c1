"""From TreeSpec to stem geometry (StemTable rows) and the inventory's ground truth."""
import numpy as np

from . import stems as st

# Taper exponents c of R(h) ~ (Z - h)^c: conifers are more conical than broadleaves.
TAPER_EXPONENT = {"conifer": (0.65, 0.85), "broadleaf": (0.55, 0.8)}


def _bark(species, rng, snag):
    if species == "conifer":
        d = rng.uniform(0.002, 0.010)       # spruce scales to pine plates
    elif rng.random() < 0.2:
        d = rng.uniform(0.005, 0.012)       # oak / ash furrows
    else:
        d = rng.uniform(0.0005, 0.0015)     # beech: smooth
    return d * (1.5 if snag else 1.0)


def add_tree_stems(table, tree, zg, sensor, rng, sweep_share):
    """Adds the stem(s) of one tree standing on ground height zg; returns the row index of its
    main stem and the rows of its fork branches."""
    tilt = np.tan(tree.lean_rad) * np.array([np.cos(tree.lean_azimuth_rad), np.sin(tree.lean_azimuth_rad)])
    h_total = tree.height_m
    # A leaning stem turns back towards the vertical (phototropism); some have a butt sweep.
    q = -tilt / (2.0 * h_total) * rng.uniform(0.0, 0.8)
    if rng.random() < sweep_share:
        az = rng.uniform(0, 2 * np.pi)
        q = q + rng.uniform(0.02, 0.06) / 25.0 * np.array([np.cos(az), np.sin(az)])
    c = rng.uniform(*TAPER_EXPONENT[tree.species])
    if tree.buttressed:
        flare, flare_l = rng.uniform(0.25, 0.5), rng.uniform(0.3, 0.7)
        butt = dict(butt_b=rng.uniform(0.15, 0.45), butt_l=rng.uniform(0.25, 0.6), butt_n=int(rng.integers(3, 7)),
                    butt_phi=rng.uniform(0, 2 * np.pi))
    else:
        flare, flare_l = rng.uniform(0.08, 0.3), rng.uniform(0.3, 0.7)
        butt = dict(butt_b=0.0, butt_l=1.0, butt_n=0, butt_phi=0.0)
    bark_d = _bark(tree.species, rng, tree.form == "snag")
    hide_az, hide_half = 0.0, 0.0
    if rng.random() < sensor.partial_visibility_share:
        hide_az = rng.uniform(-np.pi, np.pi)
        hide_half = 0.5 * np.radians(rng.uniform(*sensor.hidden_sector_deg))
    vis = rng.uniform(*sensor.tree_visibility_range)
    harmonics = dict(a2=rng.uniform(0, 0.07), a3=rng.uniform(0, 0.025), a4=rng.uniform(0, 0.015),
                     p2=rng.uniform(0, np.pi), p3=rng.uniform(0, np.pi), p4=rng.uniform(0, np.pi),
                     twist=rng.normal(0.0, 0.05))
    # The breast-height mean diameter including the lobes' share equals the drawn DBH.
    lobe_share = butt["butt_b"] * np.exp(-1.3 / butt["butt_l"]) * st.G_MEAN
    r_ref = 0.5 * tree.dbh_m / (1.0 + lobe_share)
    if tree.form in ("fork", "low_fork"):
        h_end = tree.fork_height_m
    elif tree.form == "snag":
        h_end = tree.break_height_m
    elif tree.species == "broadleaf":
        # Decurrent crown: the stem dissolves into limbs within the crown.
        h_end = tree.crown_base_m + rng.uniform(0.4, 0.7) * (h_total - tree.crown_base_m)
    else:
        h_end = h_total
    common = dict(tree=tree.id, sz=zg, ground_z=zg, hide_az=hide_az, hide_half=hide_half, vis=vis,
                  bark_d=bark_d, bark_phase=rng.uniform(0, 2 * np.pi), c=c)
    main = table.add(kind="main", sx=tree.x, sy=tree.y, tx=tilt[0], ty=tilt[1], qx=q[0], qy=q[1], h_start=-0.5,
                     h_end=h_end, r_ref=r_ref, h_ref=1.3, z_top=h_total, flare=flare, flare_l=flare_l,
                     bark_m=_furrows(r_ref, rng), **butt, **harmonics, **common)
    children = []
    if tree.form in ("fork", "low_fork"):
        rows = table.frozen([main])
        zf = tree.fork_height_m
        start = st.axis_point(rows, np.array([0]), np.array([zf]))[0]
        parent_tilt = tilt + 2.0 * q * zf
        r_fork = float(st.profile_radius(rows, np.array([zf]), np.array([0]))[0])
        phi = rng.uniform(0, 2 * np.pi)
        u = np.array([np.cos(phi), np.sin(phi)])
        for sign, dev in ((1.0, rng.uniform(8.0, 25.0)), (-1.0, rng.uniform(5.0, 20.0))):
            ct = parent_tilt + sign * np.tan(np.radians(dev)) * u
            length = (h_total - zf) * rng.uniform(0.85, 1.0)
            cq = -ct / (2.0 * length) * rng.uniform(0.2, 0.8)
            r0 = r_fork * rng.uniform(0.65, 0.8)
            ch = dict(common)
            ch["sz"] = start[2]
            children.append(table.add(
                kind="child", sx=start[0], sy=start[1], tx=ct[0], ty=ct[1], qx=cq[0], qy=cq[1], h_start=0.0,
                h_end=length, r_ref=r0, h_ref=0.0, z_top=length, flare=0.0, flare_l=1.0, butt_b=0.0, butt_l=1.0,
                butt_n=0, butt_phi=0.0, a2=0.5 * harmonics["a2"], a3=0.5 * harmonics["a3"], a4=0.0,
                p2=harmonics["p2"], p3=harmonics["p3"], p4=0.0, twist=harmonics["twist"], bark_m=_furrows(r0, rng),
                **ch))
    return main, children


def _furrows(r, rng):
    return int(max(6, round(2 * np.pi * r / rng.uniform(0.03, 0.08))))


def add_sapling_stem(table, k, x, y, zg, dbh, height, rng, vis):
    """Adds the stem of sapling `k` to `table` (StemTable): base at x, y (m, stand frame) on
    ground height zg (m), diameter `dbh` (m) at 1.3 m, `height` (m), a small random lean
    (Rayleigh of scale 3 deg) drawn from `rng`, visibility factor `vis`. Returns its row index."""
    lean = np.radians(rng.rayleigh(3.0))
    az = rng.uniform(-np.pi, np.pi)
    tilt = np.tan(lean) * np.array([np.cos(az), np.sin(az)])
    return table.add(kind="sapling", tree=k, sx=x, sy=y, sz=zg, ground_z=zg, tx=tilt[0], ty=tilt[1], qx=0.0, qy=0.0,
                     h_start=-0.2, h_end=height, r_ref=0.5 * dbh, h_ref=1.3, z_top=height * 1.05, c=0.8, flare=0.1,
                     flare_l=0.2, butt_b=0.0, butt_l=1.0, butt_n=0, butt_phi=0.0, a2=rng.uniform(0, 0.05), a3=0.0,
                     a4=0.0, p2=rng.uniform(0, np.pi), p3=0.0, p4=0.0, twist=0.0, bark_d=0.0005, bark_m=6,
                     bark_phase=0.0, vis=vis)


def inventory_stems(rows, trees, mains, children):
    """Ground-truth records of the inventory's stems: one per tree, two for a fork below
    breast height (each branch is a stem at 1.3 m). Position and diameter at h = 1.3 m
    above the base, perpendicular to the axis there."""
    out = []
    for tree, main, kids in zip(trees, mains, children):
        if tree.form == "low_fork":
            parts = [(k, 1.3 - tree.fork_height_m) for k in kids]
        else:
            parts = [(main, 1.3)]
        for part, (row, h) in enumerate(parts):
            i, hh = np.array([row]), np.array([h])
            p = st.axis_point(rows, i, hh)[0]
            d = st.axis_tangent(rows, i, hh)[0]
            base = st.axis_point(rows, np.array([main]), np.array([0.0]))[0]
            height = tree.break_height_m if tree.form == "snag" else tree.height_m
            out.append({
                "tree_id": tree.id, "part": part, "x": float(p[0]), "y": float(p[1]), "z": float(p[2]),
                "base_x": float(base[0]), "base_y": float(base[1]), "base_z": float(base[2]),
                "dbh_m": float(st.mean_diameter(rows, i, hh)[0]),
                "lean_deg": float(np.degrees(np.arccos(np.clip(d[2], -1.0, 1.0)))),
                "lean_azimuth_deg": float(np.degrees(np.arctan2(d[1], d[0]))),
                "height_m": float(height), "species": tree.species, "form": tree.form,
                "crown_base_m": tree.crown_base_m, "buttressed": tree.buttressed,
                "visible_fraction": float(1.0 - rows["hide_half"][row] / np.pi),
                "class": "snag" if tree.form == "snag" else "tree",
            })
    return out
