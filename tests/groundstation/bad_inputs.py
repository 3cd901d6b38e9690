"""A corpus of bad inputs to the `groundstation` command line (issue 11): mission files, flags, sweep
specs and report directories, each with the fragments its error must contain (the field and the value)
and the exit status. tests/groundstation/test_bad_inputs.py runs every one.

Missions are edits of the demo mission (a text replacement, so each case reads as the line a user would
have written) or of an explicit one-path mission for path coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEMO = (REPO / "missions" / "asv2_quad2_lawnmower_modified.toml").read_text()
ARCS = (REPO / "missions" / "table9_asv_arcs.toml").read_text()


@dataclass(frozen=True)
class BadInput:
    name: str
    argv: tuple[str, ...]  # {mission}, {spec}, {dir}, {file} are filled in by the test
    expect: tuple[str, ...]  # fragments of the error (stderr), e.g. the field and the value
    mission: str | bytes | None = None  # written to {mission}
    spec: str | bytes | None = None  # written to {spec} (a sweep spec beside {mission})
    files: dict[str, str | bytes] = field(default_factory=dict)  # written into {dir}
    status: int = 2


def edit(text: str, *subs: tuple[str, str], append: str = "") -> str:
    for old, new in subs:
        if old not in text:
            raise AssertionError(f"corpus: {old!r} is not in the base mission")
        text = text.replace(old, new, 1)
    return text + append


RUN = (
    "run",
    "{mission}",
    "--lockstep",
    "--no-record",
    "--quiet",
    "--port-base",
    "auto",
    "--out",
    "{dir}/out",
)


def mission_case(name: str, text: str | bytes, *expect: str) -> BadInput:
    return BadInput(name, RUN, expect, mission=text)


def demo(name: str, old: str, new: str, *expect: str, append: str = "") -> BadInput:
    return mission_case(name, edit(DEMO, (old, new), append=append), *expect)


def env(name: str, body: str, *expect: str) -> BadInput:
    """The demo mission with an [environment] table."""
    return mission_case(name, DEMO + f"\n[environment]\n{body}\n", *expect)


def fault(name: str, body: str, *expect: str, at_s: str = "10.0") -> BadInput:
    """The demo mission with one [[environment.faults]] entry at ``at_s``."""
    return mission_case(name, DEMO + f"\n[[environment.faults]]\nat_s = {at_s}\n{body}\n", *expect)


def flag(name: str, flags: tuple[str, ...], *expect: str) -> BadInput:
    return BadInput(name, (*RUN, *flags), expect, mission=DEMO)


def sweep(name: str, spec: str | bytes, *expect: str, mission: str = DEMO) -> BadInput:
    return BadInput(name, ("sweep", "{spec}", "--out", "{dir}/sweep"), expect, mission=mission, spec=spec)


SPEED = "nominal_speed_mps = 0.25"
RATE = "guidance_rate_hz = 10.0"
SEG = 'segments = [{ type = "arc", start = [0.0, 0.0], end = [16.0, 0.0], direction = "ccw" }]'
BASE = 'base = "mission.toml"\n'

CASES: list[BadInput] = [
    # ---- numbers in missions: finite, bounded, physical
    demo("speed absurd", SPEED, "nominal_speed_mps = 1e308", "nominal_speed_mps", "1e+308"),
    demo("speed above the class limit", SPEED, "nominal_speed_mps = 1.5", "nominal_speed_mps", "1.5"),
    demo("speed negative", SPEED, "nominal_speed_mps = -0.2", "nominal_speed_mps", "-0.2"),
    demo("speed nan", SPEED, "nominal_speed_mps = nan", "nominal_speed_mps", "nan"),
    demo("speed a string", SPEED, 'nominal_speed_mps = "fast"', "nominal_speed_mps", "'fast'"),
    demo("rate below 1 Hz", RATE, "guidance_rate_hz = 0.5", "guidance_rate_hz", "0.5"),
    demo("rate not whole physics steps", RATE, "guidance_rate_hz = 3.0", "guidance_rate_hz", "3", "10 ms"),
    demo("rate absurd", RATE, "guidance_rate_hz = 1e9", "guidance_rate_hz", "1e+09"),
    demo("rate zero", RATE, "guidance_rate_hz = 0.0", "guidance_rate_hz", "0"),
    demo("vehicles per SITL zero", RATE, f"{RATE}\nvehicles_per_sitl = 0", "vehicles_per_sitl", "0"),
    demo("vehicles per SITL text", RATE, f'{RATE}\nvehicles_per_sitl = "all"', "vehicles_per_sitl", "'all'"),
    demo("swath nan", "swath_m = 20.0", "swath_m = nan", "swath_m", "nan"),
    demo("swath absurd", "swath_m = 20.0", "swath_m = 1e308", "swath_m", "1e+308"),
    demo("swath negative", "swath_m = 20.0", "swath_m = -20.0", "swath_m", "-20"),
    demo("segments zero", "segments = 5", "segments = 0", "segments", "0"),
    demo("segments absurd", "segments = 5", "segments = 100000000", "segments", "100000000"),
    demo("segments fractional", "segments = 5", "segments = 2.5", "segments", "2.5"),
    demo("offset absurd", "lateral_offset_m = 2.0", "lateral_offset_m = 1e308", "lateral_offset_m", "1e+308"),
    demo(
        "arc diameter inf",
        "min_arc_diameter_m = 25.0",
        "min_arc_diameter_m = inf",
        "min_arc_diameter_m",
        "inf",
    ),
    demo("duration zero", "duration_s = 740.0", "duration_s = 0.0", "duration_s", "0"),
    demo("duration negative", "duration_s = 740.0", "duration_s = -5.0", "duration_s", "-5"),
    demo("duration nan", "duration_s = 740.0", "duration_s = nan", "duration_s", "nan"),
    demo("duration absurd", "duration_s = 740.0", "duration_s = 1e300", "duration_s", "1e+300"),
    demo("altitude absurd", "altitude_m = 10.0", "altitude_m = 1e300", "altitude_m", "1e+300"),
    demo("altitude negative", "altitude_m = 10.0", "altitude_m = -3.0", "altitude_m", "-3"),
    demo(
        "altitude on an ASV",
        'params = "medusa"',
        'params = "medusa"\naltitude_m = 5.0',
        "altitude_m",
        "surface",
    ),
    demo("home latitude nan", "lat_deg = 38.6936", "lat_deg = nan", "lat_deg", "nan"),
    demo("home latitude 91", "lat_deg = 38.6936", "lat_deg = 91.0", "lat_deg", "91"),
    demo("home heading inf", "heading_deg = 0.0", "heading_deg = inf", "heading_deg", "inf"),
    demo("home altitude absurd", "alt_m = 0.0", "alt_m = 1e12", "alt_m", "1e+12"),
    # ---- the network model: realisable and bounded
    demo(
        "GE unrealisable",
        'kind = "none"',
        'kind = "gilbert_elliott"\nmean_loss_rate = 0.9\nmean_burst_length = 1.0',
        "network.loss",
        "mean_burst_length",
    ),
    demo("bernoulli p above 1", 'kind = "none"', 'kind = "bernoulli"\np = 1.5', "p", "1.5"),
    demo("loss kind typo", 'kind = "none"', 'kind = "bernouli"', "kind", "bernouli"),
    demo("delay absurd", "delay_ms = 0.0", "delay_ms = 1e300", "delay_ms", "1e+300"),
    demo("delay negative", "delay_ms = 0.0", "delay_ms = -1.0", "delay_ms", "-1"),
    demo("jitter absurd", "jitter_ms = 0.0", "jitter_ms = 1e9", "jitter_ms", "1e+09"),
    demo("seed negative", "seed = 1", "seed = -1", "seed", "-1"),
    # ---- vehicles, ids, instances, connections
    demo("instance beyond MAVLink ids", "instance = 3", "instance = 7000", "instance", "7000"),
    demo("instance negative", "instance = 3", "instance = -1", "instance", "-1"),
    demo("instance duplicate", "instance = 3", "instance = 2", "instance", "2"),
    demo("id duplicate", 'id = "quad2"', 'id = "quad1"', "id", "quad1"),
    demo("id with a space", 'id = "quad2"', 'id = "quad 2"', "id", "quad 2"),
    demo("class typo", 'class = "asv"', 'class = "avs"', "class", "avs"),
    demo(
        "connection bad", "instance = 0", 'instance = 0\nconnection = "serial:/dev/x"', "connection", "serial"
    ),
    demo(
        "connection port too big",
        "instance = 0",
        'instance = 0\nconnection = "tcp:127.0.0.1:70000"',
        "connection",
        "70000",
    ),
    demo(
        "current on a quadcopter",
        "instance = 3",
        "instance = 3\n[vehicles.environment]\ncurrent_ne_mps = [0.1, 0.0]",
        "current_ne_mps",
        "0.1",
    ),
    demo(
        "environment nan",
        "instance = 0",
        "instance = 0\n[vehicles.environment]\ncurrent_ne_mps = [nan, 0.0]",
        "current_ne_mps",
        "nan",
    ),
    # ---- structure
    demo(
        "unknown top-level key",
        "guidance_rate_hz = 10.0",
        "guidance_rate_hz = 10.0\nguidance_rte = 5",
        "guidance_rte",
    ),
    demo("unknown vehicle key", SPEED, SPEED + "\nnominal_sped = 0.3", "nominal_sped"),
    demo("coordination law typo", 'law = "pi_consensus"', 'law = "pi_consensos"', "law", "pi_consensos"),
    demo("guidance law typo", 'law = "cole2018"', 'law = "cole2019"', "law", "cole2019"),
    demo("guidance gain negative", "k_p_e = 0.5", "k_p_e = -0.5", "k_p_e", "-0.5"),
    demo("clock mode typo", 'mode = "lockstep"', 'mode = "lokstep"', "mode", "lokstep"),
    demo("end behaviour typo", 'end_behaviour = "hold"', 'end_behaviour = "hover"', "end_behaviour", "hover"),
    demo("schema from the future", "schema = 1", "schema = 99", "schema", "99"),
    demo("name with a slash", 'name = "asv2_quad2_lawnmower_modified"', 'name = "a/b"', "name", "a/b"),
    mission_case("no vehicles", edit(DEMO, ("[[vehicles]]", "[[vehicle]]")), "vehicle"),
    mission_case(
        "vehicles not tables",
        'schema = 1\nname = "x"\nduration_s = 10.0\nvehicles = 3\n[home]\nlat_deg = 0.0\nlon_deg = 0.0\n',
        "vehicles",
        "integer",
    ),
    mission_case("home missing", edit(DEMO, ("[home]", "[hme]")), "home"),
    mission_case("toml syntax error", DEMO + "\nthis is not toml\n", "mission"),
    mission_case("binary file", b"\x00\xff\xfe\x00binary", "cannot read"),
    mission_case("empty file", "", "name", "missing"),
    # ---- path coordinates in explicit segments
    mission_case(
        "segment start nan",
        edit(ARCS, (SEG, SEG.replace("start = [0.0, 0.0]", "start = [nan, 0.0]"))),
        "start",
        "nan",
    ),
    mission_case(
        "segment end absurd",
        edit(ARCS, (SEG, SEG.replace("end = [16.0, 0.0]", "end = [1e308, 0.0]"))),
        "end",
        "1e+308",
    ),
    mission_case(
        "segment not a point",
        edit(ARCS, (SEG, SEG.replace("end = [16.0, 0.0]", 'end = "north"'))),
        "end",
        "north",
    ),
    mission_case(
        "arc too tight",
        edit(
            ARCS,
            ("allow_small_arcs = true", "allow_small_arcs = false"),
            (SEG, SEG.replace("end = [16.0, 0.0]", "end = [2.0, 0.0]")),
        ),
        "path",
        "diameter",
    ),
    # ---- [environment] (issue 15)
    env("environment preset typo", 'preset = "stormy"', "environment.preset", "stormy"),
    env("environment param name", "params = { sim_wind = 1.0 }", "environment.params.sim_wind", "capitals"),
    env("environment param not a number", 'params = { SIM_WIND_SPD = "fast" }', "SIM_WIND_SPD", "fast"),
    env("environment unknown key", 'presets = "calm"', "environment.presets", "unknown key"),
    fault("fault unknown vehicle", 'vehicle = "asv9"\nkind = "gnss_outage"\nduration_s = 5.0', "vehicle",
          "asv9"),
    fault("fault kind typo", 'vehicle = "asv1"\nkind = "gps_outage"', "kind", "gps_outage"),
    fault("gnss outage without duration", 'vehicle = "asv1"\nkind = "gnss_outage"', "duration_s", "missing"),
    fault("thruster fault on a quadcopter", 'vehicle = "quad1"\nkind = "thruster_degraded"\nfactor = 0.5',
          "kind", "thruster_degraded", "quad1", "rotor"),
    fault("rotor number beyond the rotors", 'vehicle = "quad1"\nkind = "rotor_degraded"\nmotor = 5\n'
          "factor = 0.5", "motor", "5"),
    fault("degraded factor above 1", 'vehicle = "asv1"\nkind = "thruster_degraded"\nfactor = 1.5', "factor",
          "1.5"),
    fault("thruster name typo", 'vehicle = "asv1"\nkind = "thruster_degraded"\nfactor = 0.5\n'
          'thruster = "left"', "thruster", "left", "port"),
    fault("fault after the mission", 'vehicle = "asv1"\nkind = "thruster_degraded"\nfactor = 0.5', "at_s",
          "9000", at_s="9000.0"),
    fault("overlapping degraded faults", 'vehicle = "asv1"\nkind = "thruster_degraded"\nfactor = 0.5\n'
          '[[environment.faults]]\nat_s = 20.0\nvehicle = "asv1"\nkind = "thruster_degraded"\nfactor = 0.2',
          "faults[1].at_s", "overlaps"),
    demo(
        "vehicle environment param nan",
        "instance = 0",
        "instance = 0\n[vehicles.environment]\nparams = { SIM_TIDE_SPEED = nan }",
        "params.SIM_TIDE_SPEED",
        "nan",
    ),
    # ---- command-line flags
    flag("--environment typo", ("--environment", "stormy"), "--environment", "stormy", "calm"),
    flag("--duration nan", ("--duration", "nan"), "--duration", "nan"),
    flag("--duration -5", ("--duration", "-5"), "--duration", "-5"),
    flag("--duration inf", ("--duration", "inf"), "--duration", "inf"),
    flag("--duration abc", ("--duration", "abc"), "--duration", "abc"),
    flag("--port-base abc", ("--port-base", "abc"), "--port-base", "abc"),
    flag("--port-base 0", ("--port-base", "0"), "--port-base", "0"),
    flag("--port-base 70000", ("--port-base", "70000"), "--port-base", "70000"),
    flag("--port-base past 65535 for instance 3", ("--port-base", "65530"), "instance", "65530", "65540"),
    flag("--speedup 0", ("--speedup", "0"), "--speedup", "0"),
    flag("--speedup nan", ("--speedup", "nan"), "--speedup", "nan"),
    flag("--speedup -2", ("--speedup", "-2"), "--speedup", "-2"),
    flag("--seed -1", ("--seed", "-1"), "--seed", "-1"),
    flag("--seed 1.5", ("--seed", "1.5"), "--seed", "1.5"),
    flag("--kill without @", ("--kill", "quad2"), "--kill", "quad2"),
    flag("--kill unknown vehicle", ("--kill", "zz@3"), "zz"),
    flag("--kill time nan", ("--kill", "quad2@nan"), "--kill", "nan"),
    flag("--viewer bogus", ("--viewer", "bogus"), "--viewer", "bogus"),
    flag("--vehicles-per-sitl 0", ("--vehicles-per-sitl", "0"), "--vehicles-per-sitl", "0"),
    flag("--vehicles-per-sitl two", ("--vehicles-per-sitl", "two"), "--vehicles-per-sitl", "two"),
    BadInput("--out is a file", (*RUN[:-1], "{file}"), ("--out", "not a directory"), mission=DEMO),
    BadInput("mission missing", ("run", "{dir}/nope.toml"), ("nope.toml",)),
    BadInput("mission is a directory", ("run", "{dir}"), ("directory",)),
    BadInput(
        "export --chord-error 0",
        ("export", "{mission}", "--out", "{dir}/x", "--chord-error", "0"),
        ("--chord-error", "0"),
        mission=DEMO,
    ),
    BadInput(
        "sweep --jobs 0",
        ("sweep", "{spec}", "--jobs", "0"),
        ("--jobs", "0"),
        mission=DEMO,
        spec=BASE + '[grid]\n"network.seed" = [1]\n',
    ),
    BadInput(
        "agent unknown vehicle",
        ("agent", "{mission}", "--vehicle", "zz", "--lockstep"),
        ("zz",),
        mission=DEMO,
    ),
    BadInput("router listen not an endpoint", ("router", "--listen", "nonsense"), ("listen", "nonsense")),
    BadInput(
        "router guarding without users",
        ("router", "--listen", "tcp/127.0.0.1:9", "--mission", "{mission}"),
        ("--mission", "--users"),
        mission=DEMO,
    ),
    BadInput(
        "agent credentials file missing",
        ("agent", "{mission}", "--vehicle", "asv1", "--bus-credentials", "{dir}/nope.cred"),
        ("--bus-credentials", "nope.cred"),
        mission=DEMO,
    ),
    # ---- sweep specs
    sweep("sweep spec binary", b"\x00\xff\x00", "not a text file"),
    sweep("sweep base missing", '[grid]\n"network.seed" = [1]\n', "base"),
    sweep("sweep base nonexistent", 'base = "nope.toml"\n[grid]\n"network.seed" = [1]\n', "nope.toml"),
    sweep("sweep grid empty", BASE + "[grid]\n", "grid"),
    sweep("sweep grid value not a list", BASE + '[grid]\n"network.seed" = 1\n', "network.seed", "1"),
    sweep(
        "sweep vehicle index beyond",
        BASE + '[grid]\n"vehicles.7.nominal_speed_mps" = [0.3]\n',
        "vehicles.7",
        "4",
    ),
    sweep(
        "sweep vehicles indexed by name",
        BASE + '[grid]\n"vehicles.asv1.nominal_speed_mps" = [0.3]\n',
        "vehicles",
        "asv1",
    ),
    sweep("sweep key inside a number", BASE + '[grid]\n"duration_s.x" = [1]\n', "duration_s", "float"),
    sweep("sweep set not a table", BASE + 'set = [1, 2]\n[grid]\n"network.seed" = [1]\n', "set"),
    sweep("sweep jobs zero", BASE + 'jobs = 0\n[grid]\n"network.seed" = [1]\n', "jobs", "0"),
    sweep(
        "sweep record not a boolean", BASE + 'record = "yes"\n[grid]\n"network.seed" = [1]\n', "record", "yes"
    ),
    sweep("sweep unknown key", BASE + 'grids = 1\n[grid]\n"network.seed" = [1]\n', "grids"),
    sweep(
        "sweep point invalid", BASE + '[grid]\n"network.loss" = [{ kind = "bernoulli", p = 2.0 }]\n', "p", "2"
    ),
    sweep("sweep empty key part", BASE + '[grid]\n"network..seed" = [1]\n', "network..seed"),
    # ---- report directories
    BadInput("report of a missing directory", ("report", "{dir}/nothing"), ("nothing", "not a directory")),
    BadInput("report of an empty directory", ("report", "{dir}"), ("timeseries.csv", "missing")),
    BadInput(
        "report of a binary timeseries",
        ("report", "{dir}"),
        ("not text",),
        files={"timeseries.csv": b"\x00\xff", "summary.json": "{}", "events.csv": "", "paths.json": "{}"},
    ),
]
