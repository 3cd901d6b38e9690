"""coopsim autopilot: the firmware side of a vehicle (inner loops, modes, MAVLink endpoint).

Never imports ``sitl`` or ``groundstation``: the same code would run on a real vehicle.
"""

from pathlib import Path

# The controller parameter sets (``autopilot/params/<name>.toml``), passed to ``paramfile.load``.
PARAMS_DIR = Path(__file__).resolve().parent / "params"
