"""Configuration of the independent stand model (sylva.standgen).

Defaults describe a managed Central European mixed stand of the kind the paper's test sites
are (Swiss mixed conifer/broadleaf forest, 0.03-0.14 trees/m^2, stems of 0.1-0.8 m) and a
ground-based mobile scan of it. Each default names where it comes from. Nothing here was
chosen by running sylva on the result.
"""
import dataclasses
import json
from dataclasses import dataclass, field

#: Sensor presets: points per m^2 of surface near the ground, range noise, share of stems seen
#: from one side only, and how fast the sampling density falls with height above ground.
SENSOR_PRESETS = {
    # Mobile (walked or driven) scan: a few hundred points per m^2 of surface in the lowest
    # metres after the usual 1-2 cm thinning, 1-2 cm cloud thickness from SLAM and sensor noise
    # (handheld MLS studies report 1-3 cm stem-surface noise), stems seen from several sides.
    "mls": {"points_per_m2": 350.0, "range_noise_m": 0.012, "partial_visibility_share": 0.25,
            "density_halving_height_m": 6.0, "ground_density_factor": 0.6},
    # Static terrestrial scan of few positions: millimetre noise, thousands of points per m^2 on
    # near stems, many stems seen from one side (single-scan shadows).
    "tls": {"points_per_m2": 2000.0, "range_noise_m": 0.003, "partial_visibility_share": 0.5,
            "density_halving_height_m": 5.0, "ground_density_factor": 0.4},
}


@dataclass
class TerrainConfig:
    """The terrain of a stand (sylva.standgen.terrain): a plane of `slope_percent`, a
    trough across the fall line, lattice-spline relief, windthrow pit-mound pairs and the
    wheel ruts of the skid trail. Lengths and heights in metres, in the stand's local frame
    (x, y in [0, size])."""

    slope_percent: float = 12.0            #: moderate hillside; the HEAP walks 30 % and more (use 30-60 to test that)
    slope_azimuth_deg: float = None        #: direction of steepest ascent; None: drawn from the seed
    valley_depth_m: float = 0.6            #: gentle trough across the fall line (m at the stand's corners)
    relief_rms_m: float = 0.35             #: RMS of the first relief octave (undulating forest floor)
    relief_wavelength_m: float = 18.0      #: wavelength of the first octave (m); octaves halve it
    relief_octaves: int = 3                #: octaves of the relief, each of half the wavelength: 18, 9, 4.5 m
    pit_mounds_per_ha: float = 15.0        #: windthrow pit-mound pairs (Central European old stands: 5-40 per ha)
    mound_radius_m: tuple = (0.6, 1.6)     #: mound radii (min, max): root-plate mounds are 1-3 m across
    mound_height_m: tuple = (0.15, 0.5)    #: mound heights (min, max): 0.2-0.6 m high, the pit ~0.7 as deep
    rut_depth_m: float = 0.12              #: wheel ruts of forwarders on the skid trail (0.05-0.3 m)
    rut_width_m: float = 0.6               #: width of each rut (m)
    rut_spacing_m: float = 2.2             #: track width of a forwarder

    def validate(self):
        """Raises ValueError naming the field (``terrain.<field>``) and its allowed range
        when a value is not a number in it, a (min, max) pair is not ordered, or
        relief_octaves is not an integer in [0, 8]."""
        _check(self, "terrain.", {"slope_percent": (0.0, 150.0), "valley_depth_m": (-20.0, 20.0),
                                  "relief_rms_m": (0.0, 20.0), "relief_wavelength_m": (1.0, 1000.0),
                                  "pit_mounds_per_ha": (0.0, 1000.0), "rut_depth_m": (0.0, 1.0),
                                  "rut_width_m": (0.05, 5.0), "rut_spacing_m": (0.0, 10.0)},
               {"mound_radius_m": (0.1, 10.0), "mound_height_m": (0.0, 5.0)})
        if self.slope_azimuth_deg is not None:
            _finite_range(self.slope_azimuth_deg, -720.0, 720.0, "terrain.slope_azimuth_deg")
        if not (isinstance(self.relief_octaves, int) and 0 <= self.relief_octaves <= 8):
            raise ValueError("terrain.relief_octaves must be an integer in [0, 8], got {!r}".format(self.relief_octaves))


@dataclass
class SensorConfig:
    """The simulated scan: how densely the surfaces are sampled and how noisy the points
    are. `preset` ("mls" or "tls", see SENSOR_PRESETS) fills the fields left None;
    resolved() gives the filled copy."""

    preset: str = "mls"                    #: mls | tls: fills the fields left None below
    points_per_m2: float = None            #: surface sampling density in the lowest metres
    range_noise_m: float = None            #: isotropic Gaussian noise (sigma) on every point
    partial_visibility_share: float = None  #: share of stems with a sector never seen (one-sided scanning)
    hidden_sector_deg: tuple = (80.0, 200.0)  #: width of that unseen sector
    density_halving_height_m: float = None  #: density halves every so many metres above 2 m (range, occlusion)
    ground_density_factor: float = None    #: ground sampled sparser than stems (grazing incidence, litter)
    tree_visibility_range: tuple = (0.5, 1.0)  #: per-tree density factor: occlusion by neighbours
    outlier_share: float = 2e-4            #: isolated returns in the air and below the ground (multipath)

    def resolved(self):
        """A copy with the preset's values in the fields left None."""
        if self.preset not in SENSOR_PRESETS:
            raise ValueError("sensor.preset must be one of {}, got '{}'".format(", ".join(SENSOR_PRESETS), self.preset))
        out = dataclasses.replace(self)
        for k, v in SENSOR_PRESETS[self.preset].items():
            if getattr(out, k) is None:
                setattr(out, k, v)
        return out

    def validate(self):
        """Raises ValueError for an unknown preset, or naming the field
        (``sensor.<field>``) and its allowed range when a value of the resolved config is out
        of it or a (min, max) pair is not ordered."""
        _check(self.resolved(), "sensor.", {"points_per_m2": (1.0, 1e6), "range_noise_m": (0.0, 1.0),
                                            "partial_visibility_share": (0.0, 1.0),
                                            "density_halving_height_m": (0.1, 1e4),
                                            "ground_density_factor": (0.0, 10.0), "outlier_share": (0.0, 0.1)},
               {"hidden_sector_deg": (0.0, 360.0), "tree_visibility_range": (0.0, 1.0)})


@dataclass
class StandConfig:
    """Everything that decides a generated stand: its size, the seed, the tree population
    (density, species mix, sizes, forms), the understory and deadwood, the output frame
    (`heights`, `origin`), the terrain and the sensor. The same config gives the same stand
    (sylva.standgen.generate()). Lengths in metres, densities per hectare, shares in [0, 1].
    Read and written as YAML or JSON (load(), save(), from_dict(), to_dict())."""

    size_x_m: float = 60.0                 #: stand extent along x (m, local frame)
    size_y_m: float = 60.0                 #: stand extent along y (m, local frame)
    seed: int = 1                          #: random seed: the same config and seed give the same stand
    trees_per_ha: float = 830.0            #: stems >= dbh_min per ha; 300-1500 in managed Central European stands
    conifer_share: float = 0.6             #: mixed stand (paper: evergreen and deciduous; one spruce site)
    clustering: float = 0.3                #: share of trees in clumps (natural regeneration groups), rest at random
    dbh_min_m: float = 0.08                #: inventory threshold (NFI: 7-12 cm)
    dbh_weibull_shape: float = 1.8         #: uneven-aged mixed stand: right-skewed DBH distribution
    dbh_weibull_scale_m: float = 0.2       #: mean DBH ~0.26 m
    dbh_max_m: float = 0.9                 #: cap of the DBH draw (m)
    lean_deg_rms: float = 3.0              #: most stems lean a few degrees
    strong_lean_share: float = 0.06        #: a few lean 8-20 deg (slope, wind, light)
    sweep_share: float = 0.3               #: share of stems with a curved axis (butt sweep)
    fork_share: float = 0.08               #: stems forked above breast height (broadleaves, damaged conifers)
    low_fork_share: float = 0.03           #: forked below breast height: two stems in the inventory
    snag_share: float = 0.04               #: standing dead trees with a broken top
    buttress_share: float = 0.15           #: strongly flared / buttressed bases (old beech, spruce root swell)
    low_crown_share: float = 0.15          #: crowns reaching down to 0.5-2.5 m (edge and understory spruce)
    dead_branch_share: float = 0.6         #: conifers with dead branch stubs below the live crown
    trail_width_m: float = 4.0             #: one skid trail through the stand (0: none)
    saplings_per_ha: float = 600.0         #: regeneration below the inventory threshold
    shrubs_per_ha: float = 300.0           #: hazel/bramble/holly clumps
    herb_cover: float = 0.25               #: share of the ground under ferns/grass/bilberry (0.1-0.6 m)
    stumps_per_ha: float = 80.0            #: thinning stumps
    logs_per_ha: float = 40.0              #: lying deadwood
    debris_per_ha: float = 1500.0          #: fallen branches and twigs on the floor
    heights: str = "absolute"              #: absolute | normalised (height above the terrain)
    origin: tuple = (2600000.0, 1200000.0, 500.0)  #: added to x, y, z: Swiss LV95-like projected coordinates
    terrain: TerrainConfig = field(default_factory=TerrainConfig)  #: the ground (TerrainConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)  #: the simulated scan (SensorConfig)

    def validate(self):
        """Checks every field, the terrain's and the sensor's: ValueError naming the field
        and what it must be (a seed that is not an integer >= 0, a number out of its range,
        `heights` other than "absolute" or "normalised", an origin that is not three finite
        numbers)."""
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError("seed must be an integer >= 0, got {!r}".format(self.seed))
        shares = ("conifer_share", "clustering", "strong_lean_share", "sweep_share", "fork_share", "low_fork_share",
                  "snag_share", "buttress_share", "low_crown_share", "dead_branch_share", "herb_cover")
        per_ha = ("saplings_per_ha", "shrubs_per_ha", "stumps_per_ha", "logs_per_ha", "debris_per_ha")
        _check(self, "", {"size_x_m": (2.0, 5000.0), "size_y_m": (2.0, 5000.0), "trees_per_ha": (0.0, 10000.0),
                          "dbh_min_m": (0.02, 2.0), "dbh_max_m": (self.dbh_min_m, 3.0),
                          "dbh_weibull_shape": (0.3, 20.0), "dbh_weibull_scale_m": (0.005, 3.0),
                          "lean_deg_rms": (0.0, 30.0), "trail_width_m": (0.0, 20.0),
                          **{n: (0.0, 1.0) for n in shares}, **{n: (0.0, 1e5) for n in per_ha}})
        if self.heights not in ("absolute", "normalised"):
            raise ValueError("heights must be 'absolute' or 'normalised', got '{}'".format(self.heights))
        if len(self.origin) != 3:
            raise ValueError("origin must be three numbers X, Y, Z, got {!r}".format(self.origin))
        for v in self.origin:
            _finite_range(v, -1e8, 1e8, "origin")
        self.terrain.validate()
        self.sensor.validate()

    # -- dict / YAML / JSON ---------------------------------------------------------------
    def to_dict(self):
        """The config as a nested dict (terrain and sensor as dicts of their own)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d):
        """The config of dict `d` (as to_dict() gives; None or missing keys: the defaults),
        validated. ValueError for an unknown key (of the config, ``terrain`` or ``sensor``),
        a ``terrain`` or ``sensor`` that is not a mapping, or a value validate() rejects."""
        d = dict(d or {})
        unknown = set(d) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ValueError("StandConfig: unknown field(s) {}".format(", ".join(sorted(unknown))))
        terrain = _sub(TerrainConfig, d.pop("terrain", None), "terrain")
        sensor = _sub(SensorConfig, d.pop("sensor", None), "sensor")
        for k in ("origin",):
            if k in d:
                d[k] = tuple(d[k])
        c = cls(terrain=terrain, sensor=sensor, **d)
        c.validate()
        return c

    @classmethod
    def load(cls, path):
        """From YAML (.yaml/.yml) or JSON; ValueError naming the file on bad content."""
        with open(path) as f:
            text = f.read()
        try:
            if path.endswith((".yaml", ".yml")):
                import yaml

                data = yaml.safe_load(text)
            else:
                data = json.loads(text)
        except Exception as exc:  # parse errors of either format
            raise ValueError("{}: not a valid stand config: {}".format(path, exc))
        try:
            return cls.from_dict(data)
        except (TypeError, ValueError) as exc:
            raise ValueError("{}: {}".format(path, exc))

    def save(self, path):
        """Writes the config to `path`: YAML for a .yaml or .yml name, else JSON; load()
        reads it back to an equal config. OSError when the file cannot be written."""
        data = self.to_dict()
        with open(path, "w") as f:
            if path.endswith((".yaml", ".yml")):
                import yaml

                yaml.safe_dump(_plain(data), f, sort_keys=False)
            else:
                json.dump(_plain(data), f, indent=2)
                f.write("\n")


def _plain(d):
    if isinstance(d, dict):
        return {k: _plain(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [_plain(v) for v in d]
    return d


def _sub(cls, d, name):
    if d is None:
        return cls()
    if not isinstance(d, dict):
        raise ValueError("{} must be a mapping".format(name))
    unknown = set(d) - {f.name for f in dataclasses.fields(cls)}
    if unknown:
        raise ValueError("{}: unknown field(s) {}".format(name, ", ".join(sorted(unknown))))
    d = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}
    return cls(**d)


def _check(obj, prefix, ranges, pairs=None):
    """Each field in `ranges` a number within its (lo, hi); each in `pairs` a (min, max) within it."""
    for name, (lo, hi) in ranges.items():
        _finite_range(getattr(obj, name), lo, hi, prefix + name)
    for name, (lo, hi) in (pairs or {}).items():
        _pair(getattr(obj, name), lo, hi, prefix + name)


def _finite_range(v, lo, hi, name):
    try:
        ok = lo <= float(v) <= hi
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError("{} must be a number in [{}, {}], got {!r}".format(name, lo, hi, v))


def _pair(v, lo, hi, name):
    if not (isinstance(v, (tuple, list)) and len(v) == 2):
        raise ValueError("{} must be two numbers (min, max), got {!r}".format(name, v))
    _finite_range(v[0], lo, hi, name)
    _finite_range(v[1], lo, hi, name)
    if v[0] > v[1]:
        raise ValueError("{} must be (min, max) with min <= max, got {!r}".format(name, v))
