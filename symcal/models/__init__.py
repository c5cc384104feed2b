"""The built-in robot models (TOML) and the paper's Table 2 deviations."""

from pathlib import Path

#: the folder that holds the built-in model files
MODELS_DIR = Path(__file__).resolve().parent
