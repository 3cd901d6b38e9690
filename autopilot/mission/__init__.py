"""The MAVLink mission microservice and mission execution, apart from any transport.

    items.py     MissionItem (MISSION_ITEM_INT's fields), validation per mission type and command,
                 MISSION_ITEM <-> MISSION_ITEM_INT, positions in the NED frame
    store.py     the mission, fence and rally lists with their capacities, kept in the vehicle's
                 state file (autopilot.storage)
    protocol.py  the upload / download / partial-write / clear / set-current state machine: messages
                 in, replies out, times given (no sockets)
    executor.py  AP_Mission's command sequencing: the current NAV and DO commands, DO_JUMP counters,
                 what happens at the end; the flight modes run the commands themselves

Every behaviour copied from ArduPilot is listed with its source file in docs/reference/ardupilot.md §8.
"""
