"""The repository's paths, for every test module (tests/support is on pytest's pythonpath)."""

from pathlib import Path

#: the repository root
ROOT = Path(__file__).resolve().parents[2]
#: the bundled model files
MODELS = ROOT / "studies" / "models"
#: the Fig. 7 VGT model, as a path text for study files
FIG7 = (MODELS / "fig7.toml").as_posix()
