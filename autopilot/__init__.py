"""coopsim autopilot: the firmware side of a vehicle (inner loops, modes, MAVLink endpoint).

Never imports ``sitl`` or ``groundstation``: the same code would run on a real vehicle.
"""
