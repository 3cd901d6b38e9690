"""First part of `make demo`: both vehicles' inner-loop step responses beside the report's figures.

The mission itself follows (groundstation run, see the Makefile).
"""

from __future__ import annotations

from sitl.figures import asv as figures_asv
from sitl.figures import quad as figures_quad

# (key in the figures dict, what it is, the report's figure, its value and unit)
ASV_ROWS = (
    ("heading_rise_s", "heading step 10 deg, rise 10-90 %", "Fig. 7", 10.0, "s"),
    ("heading_sse_deg", "heading steady-state error", "Fig. 7", 0.0, "deg"),
    ("speed_rise_s", "speed step 0.2 m/s, rise 10-90 %", "Fig. 8", 8.0, "s"),
)
QUAD_ROWS = (
    ("position_north_settle_s", "position step 1 m, settle 5 %", "Fig. 11", 4.0, "s"),
    ("position_north_disturbance_m", "other axis disturbed by", "Fig. 11", 0.1, "m"),
    ("climb_settle_s", "climb 1 m, settle 5 %", "Fig. 12", 5.0, "s"),
    ("roll_settle_s", "roll step pi/4, settle", "Fig. 13", 2.0, "s"),
    ("pitch_settle_s", "pitch step pi/4, settle", "Fig. 13", 2.0, "s"),
    ("yaw_settle_s", "yaw step pi/4, settle", "Fig. 13", 2.0, "s"),
)


def _table(title: str, figures: dict[str, float], rows) -> None:
    print(f"\n{title}")
    print(f"  {'response':<36} {'ours':>9} {'report':>9}")
    for key, what, fig, report, unit in rows:
        print(f"  {what:<36} {figures[key]:>7.3f} {unit:<3}{report:>5.1f} {unit:<3} ({fig})")


def main() -> None:
    _table("ASV (medusa parameter set): inner loops", figures_asv.step_response_figures(), ASV_ROWS)
    _table("Quadcopter (quad-cole2018): inner loops", figures_quad.step_response_figures(), QUAD_ROWS)
    print()


if __name__ == "__main__":
    main()
