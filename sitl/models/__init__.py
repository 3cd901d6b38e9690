"""Vehicle physics as pure functions and small state machines, no firmware and no I/O:

    asv.py       MEDUSA 3-DOF hull (report section 3.1.1)
    thruster.py  one MEDUSA thruster chain: dead zone, quantisation, delay, lag, thrust curve
    quad.py      quadcopter 6-DOF rigid body (report section 3.2)
    rotor.py     quadcopter rotor speed limits and optional motor lag
"""
