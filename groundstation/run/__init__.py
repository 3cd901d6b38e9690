"""Running a mission: the pure per-vehicle agent (``agent``), bring-up (``bringup``), the frame clock
(``frames``) and the mission loop that ties them together (``mission_run``).

Import from the modules: ``agent`` is pure maths, the others open links and the Zenoh bus.
"""
