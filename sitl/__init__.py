"""coopsim SITL: vehicle physics, actuators, environment and clock, running the autopilot firmware."""

from pathlib import Path

# The physics parameter sets (``sitl/params/<name>.toml``), passed to ``autopilot.paramfile.load``.
PARAMS_DIR = Path(__file__).resolve().parent / "params"
