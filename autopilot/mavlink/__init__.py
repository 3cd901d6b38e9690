"""The vehicle's MAVLink 2 endpoint (server side), in parts:

    endpoint.py  MavlinkEndpoint: sockets, receive and dispatch, handlers, sending, the tlog
    links.py     Link, UdpLink, TcpLink: one parser/encoder, sequence and signing state per client
    streams.py   the SRn_ stream groups and each link's schedule
    messages.py  the telemetry messages built from the firmware's state, and their field clamps
    signing.py   signing keys and timestamps

Dialect: ardupilotmega, MAVLink 2 (pymavlink ``dialects.v20``).
"""
