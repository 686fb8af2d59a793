"""MJCF files and parameter sets (TOML): the physics of hydrotwin lives here.

The package only names the files; :mod:`twin` loads and assembles them.
"""
from pathlib import Path

MODELS_DIR = Path(__file__).resolve().parent
BENCH_XML = MODELS_DIR / "bench.xml"
BENCH_TOML = MODELS_DIR / "bench.toml"
PHANTOM_XML = MODELS_DIR / "phantom.xml"
