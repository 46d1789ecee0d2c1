"""sylva.standgen: an independent stand model for testing sylva on data it did not make.

A seeded generator of forest stands with ground truth, written in numpy and sharing no code
or modelling choice with sylva::sim: surfaces sampled uniformly by area (no ray casting),
power-taper stems with butt swell, buttresses, irregular sections and bark, leaning, sweeping
and forked stems, snags, conifer and broadleaf crowns (some starting low), dead branch stubs,
saplings, shrubs, a herb layer, stumps, logs and debris on a terrain of slope, trough, lattice
relief, pit-mound pairs and wheel ruts. See docs/stand_models.md.

    from sylva import standgen
    stand = standgen.generate(standgen.StandConfig(seed=3))
    stand.write("out/stand3")          # cloud.las, ground_truth.json, stems.csv, ...
"""
from .config import SENSOR_PRESETS, SensorConfig, StandConfig, TerrainConfig
from .generator import generate
from .stand import Stand
from .surfaces import CLASS_NAMES

__all__ = ["CLASS_NAMES", "SENSOR_PRESETS", "SensorConfig", "Stand", "StandConfig", "TerrainConfig", "generate"]
