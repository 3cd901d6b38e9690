"""What surrounds the simulated vehicles (docs/environment.md).

``constant``: the constant current and wind of the SITL's ``--current`` / ``--wind`` flags, which the
vehicle is built with. ``wind``, ``current`` and ``waves``: the seeded, time-varying disturbances
(Dryden turbulence, a Gauss-Markov current, a wave spectrum); ``params``: their SIM_* parameters;
``model``: the per-step driver the SITL runner calls, which leaves the vehicle untouched while every
disturbance is off (the ``ideal`` preset is bit-identical to a run without this package).
"""

from sitl.environment.constant import Current, Environment, Wind

__all__ = ["Current", "Environment", "Wind"]
