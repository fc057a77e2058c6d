"""`sfe simulate`: fly a scenario with a truth simulator (the RCAM 6-DOF, or a JSBSim aircraft with
`--truth jsbsim:NAME`, core/jsbsim/truth.py) and write its sensor log (CSV, columns in README.md,
section Sensor logs). A ground contact ends the flight: the log stops at the
contact, its metadata say `ground_contact: True` and the time, and so does the closing message."""

from __future__ import annotations

import math
import time

from server.commands.common import add_truth_arguments, bounded


def register(sub) -> None:
    p = sub.add_parser("simulate", help="fly a scenario and write the sensor log (CSV)")
    p.add_argument(
        "--scenario",
        default="nominal",
        metavar="NAME|FILE",
        help="scenario name from scenarios/ or a path to a scenario file (default: nominal)",
    )
    add_truth_arguments(p)
    p.add_argument("--out", required=True, metavar="LOG.csv", help="sensor log to write")
    p.add_argument(
        "--duration-s",
        type=bounded(0.1, 86400.0, "s"),
        default=None,
        help="simulated time (default: the scenario's duration_s)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise and turbulence (default 0)")
    p.add_argument(
        "--rate-hz",
        type=bounded(50.0, 1000.0, "Hz"),
        default=100.0,
        help="sensor sample rate of the log (default 100); the RK4 runs at the smallest "
        "multiple of it that is at least 100 Hz",
    )
    p.add_argument("--no-excitation", action="store_true", help="fly without the identification excitation")
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from core.jsbsim.truth import truth_simulator
    from core.scenario import load_scenario
    from core.sensor_log import write_sensor_log

    scenario = load_scenario(args.scenario)
    duration = scenario.duration_s if args.duration_s is None else args.duration_s
    sim = truth_simulator(
        args.truth,
        scenario,
        aircraft=args.aircraft,
        seed=args.seed,
        rate_hz=args.rate_hz * math.ceil(100.0 / args.rate_hz - 1e-9),
        excitation=not args.no_excitation,
        sensor_rate_hz=args.rate_hz,
    )
    n = int(round(duration * args.rate_hz))
    rows = np.empty((n, sim.sensor_row().size))
    t0 = time.perf_counter()
    k = 0
    while k < n and not sim.ground_contact:
        sim.step(sim.steps_per_sample)
        rows[k] = sim.sensor_row()
        k += 1
    wall = time.perf_counter() - t0
    write_sensor_log(
        args.out,
        rows[:k],
        {
            "scenario": scenario.name,
            "seed": args.seed,
            "rate_hz": args.rate_hz,
            "excitation": not args.no_excitation,
            "source": f"sfe simulate ({'RCAM 6-DOF' if args.truth == 'rcam' else args.truth} truth)",
            "terrain_elevation_m": scenario.terrain_elevation_m,
            "ground_contact": sim.ground_contact,
            "ground_contact_t_s": sim.ground_contact_t_s,
        },
    )
    flown = sim.t_s
    print(
        f"scenario {scenario.name}: {flown:g} s simulated in {wall:.2f} s ({flown / wall:.0f}x real time), "
        f"{k} samples written to {args.out}"
    )
    if sim.ground_contact:
        print(
            f"GROUND CONTACT at t = {sim.ground_contact_t_s:.2f} s (terrain {scenario.terrain_elevation_m:g} m): "
            f"the flight ended there, {duration - flown:.2f} s of the {duration:g} s not flown"
        )
    return 0
