"""The simulated sensors (docs/sensors.md): GNSS, IMU, compass and barometer sampled from the true
state every physics step, seeded, with ArduPilot SITL's SIM_ parameters (``params.py``)."""

from sitl.sensors.suite import SensorSuite

__all__ = ["SensorSuite"]
