"""coopsim SITL: vehicle physics, actuators, environment and clock, running the autopilot firmware."""
