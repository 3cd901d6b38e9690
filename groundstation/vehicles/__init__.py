"""The vehicles as the ground station reaches them: a MAVLink link to each (``link``) and the launcher of
the SITL processes a mission asks for (``fleet``). Nothing here imports the SITL or the firmware."""
