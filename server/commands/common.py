"""Argument types and helpers the `sfe` subcommands share.

Imported by every command's parser, so it imports numpy and the core models only inside the
helpers that use them (server/cli.py: start-up cost)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

    from core.rcam.vgamma import VGammaModel
    from core.scenario import Scenario


def grid(text: str) -> tuple[float, float, int]:
    """`LO:HI:N` -> (LO, HI, N): N points from LO to HI inclusive."""
    try:
        lo_text, hi_text, n_text = text.split(":")
        lo, hi, n = float(lo_text), float(hi_text), int(n_text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not LO:HI:N (e.g. 40:160:121)") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo or not 2 <= n <= 4001:
        raise argparse.ArgumentTypeError(f"{text!r}: need LO < HI and 2 <= N <= 4001")
    return lo, hi, n


def _ranged(convert, noun: str, lo, hi, unit: str = ""):
    """argparse type: `convert(text)` within [lo, hi], else an error naming the allowed range."""
    u = f" {unit}" if unit else ""

    def parse(text: str):
        try:
            x = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {noun}") from None
        if not lo <= x <= hi:
            raise argparse.ArgumentTypeError(f"{x:g}{u} is outside the allowed range [{lo:g}, {hi:g}]{u}")
        return x

    return parse


def bounded(lo: float, hi: float, unit: str):
    """argparse type: a float in [lo, hi]."""
    return _ranged(float, "a number", lo, hi, unit)


def bounded_int(lo: int, hi: int):
    """argparse type: an integer in [lo, hi]."""
    return _ranged(int, "an integer", lo, hi)


def linspace(spec: tuple[float, float, int]) -> np.ndarray:
    import numpy as np

    return np.linspace(*spec)


def add_aircraft_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--aircraft",
        default="rcam",
        metavar="NAME|FILE",
        help="aircraft file: a shipped name (rcam, 737) or a path to a TOML file "
        "(README: How to add an aircraft; default: rcam)",
    )


def add_truth_arguments(p: argparse.ArgumentParser) -> None:
    """`--truth` and `--aircraft` of the commands that fly a truth simulator (simulate, serve)."""
    p.add_argument(
        "--truth",
        default="rcam",
        metavar="rcam|citation|jsbsim:NAME",
        help="the truth simulator: the RCAM 6-DOF (default), the damaged Citation II (sfe serve only; as "
        "--aircraft citation) or the JSBSim aircraft NAME (needs jsbsim)",
    )
    p.add_argument(
        "--aircraft",
        default=None,
        metavar="NAME|FILE",
        help="aircraft file of the flown aircraft, which the estimator identifies and the envelope uses "
        "(default: the truth's: rcam, or NAME of jsbsim:NAME; README: How to add an aircraft); 'citation': "
        "the damaged Citation II of seed 001, its truth, envelope database and PFD (sfe serve)",
    )


def add_grid_arguments(p: argparse.ArgumentParser, V_default: tuple, gamma_default: tuple, gamma_help: str) -> None:
    """`--V-mps LO:HI:N` and `--gamma-deg LO:HI:N` (grids of `grid`), with the command's defaults."""
    lo, hi, n = V_default
    p.add_argument(
        "--V-mps",
        type=grid,
        default=V_default,
        metavar="LO:HI:N",
        help=f"airspeed grid [m/s] (default {lo:g}:{hi:g}:{n})",
    )
    p.add_argument(
        "--gamma-deg",
        type=grid,
        default=gamma_default,
        metavar="LO:HI:N",
        help=f"flight-path angle grid [deg] (default {gamma_help})",
    )


def add_scenario_arguments(p: argparse.ArgumentParser) -> None:
    add_aircraft_argument(p)
    p.add_argument(
        "--scenario",
        default="nominal",
        metavar="NAME|FILE",
        help="scenario name from scenarios/ or a path to a scenario file (default: nominal)",
    )
    p.add_argument(
        "--at-s",
        type=bounded(0.0, 86400.0, "s"),
        default=None,
        metavar="T",
        help="evaluate the scenario's aircraft condition at time T (default: after its last event)",
    )
    p.add_argument(
        "--altitude-m",
        type=bounded(-500.0, 12000.0, "m"),
        default=None,
        help="ISA altitude for the air density (default: the parameter file's sea-level density)",
    )


def scenario_model(args, scenario: str | None = None) -> tuple[Scenario, VGammaModel]:
    """The reduced model of the scenario's aircraft condition (oracle coefficients) applied to the
    --aircraft's parameters, at the parameter file's sea-level density unless --altitude-m is given:
    the scenario's own altitude is where the simulator flies it, not where the offline commands
    evaluate (the papers' numbers are sea level)."""
    from core.rcam.parameters import load_aircraft
    from core.rcam.vgamma import vgamma_model
    from core.scenario import condition_at, load_scenario

    sc = load_scenario(scenario or args.scenario)
    params = load_aircraft(args.aircraft)
    check_scenario_aircraft(sc, params.name)
    rho = None
    if getattr(args, "altitude_m", None) is not None:
        from core.atmosphere import density  # ambiance imports scipy.optimize: only when asked

        rho = density(args.altitude_m)
    return sc, vgamma_model(params, condition_at(sc, args.at_s), rho=rho)


def check_scenario_aircraft(sc: Scenario, aircraft: str) -> None:
    """A scenario's condition (lift/drag scales, thrust fraction, alpha and stabilizer changes) is
    relative to the nominal aircraft, so an RCAM scenario applies to any aircraft file; a scenario
    written for one other aircraft applies only to it; the Citation (its own events) flies only its own."""
    if sc.aircraft != aircraft and (sc.aircraft != "rcam" or aircraft == "citation"):
        raise ValueError(f"scenario {sc.name!r} is for aircraft {sc.aircraft!r}, not {aircraft!r}")


def json_array(a: np.ndarray, digits: int = 6):
    """Nested lists with NaN -> null (JSON has no NaN)."""
    import numpy as np

    a = np.asarray(a)
    if a.dtype == bool:
        return a.tolist()
    rounded = np.round(a.astype(float), digits)
    return (
        [[None if not math.isfinite(v) else v for v in row] for row in rounded.tolist()]
        if a.ndim == 2
        else [None if not math.isfinite(v) else v for v in rounded.tolist()]
    )


def print_json(payload: dict) -> None:
    json.dump(payload, sys.stdout, allow_nan=False)
    sys.stdout.write("\n")
