"""coopsim ground station: missions, path following, coordination over Zenoh, recording.

Reaches vehicles only through MAVLink and neighbours only through Zenoh; never imports
``sitl`` or ``autopilot``.
"""
