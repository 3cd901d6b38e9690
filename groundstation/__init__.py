"""coopsim ground station: missions, path following, coordination over Zenoh, recording.

Reaches vehicles only through MAVLink and neighbours only through Zenoh; never imports
``sitl`` or ``autopilot``.

- ``profiles``: one VehicleProfile per vehicle class (the only place that knows what a class is);
- ``mission``: the mission file (reader, schema) and the paths (geometry, tracker, builders);
- ``guidance``: path-following laws by name (GUIDANCE_LAWS);
- ``coordination``: coordination laws by name (COORDINATION_LAWS), the coordinator, topologies, and
  the Zenoh bus with its wire format and network model;
- ``vehicles``: the MAVLink link to one vehicle and the SITL launcher;
- ``run``: the agent (pure), bring-up, the frame clock and the mission loop;
- ``outputs``: the run-output contract, the results writer, metrics, recorder, report and sweep;
- ``cli``: the ``groundstation`` command.
"""
