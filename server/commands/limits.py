"""`sfe limits`: the PFD `limits` object (docs/INTERFACES.md, docs/limits.schema.json) for one state, offline.

The envelope is an exact solve (core.rcam.envelope, its product grid) for the scenario's aircraft
condition with oracle coefficients, at the given bank angle and the ISA density of the given altitude; the state's
angle of attack is the trim angle (NaN/null where no trim exists) and sideslip is zero. The frame is
built by the server's own pipeline (core.estimator.pipeline.limits_frame).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from server.commands.common import add_aircraft_argument, bounded, check_scenario_aircraft, print_json

if TYPE_CHECKING:  # the estimator and the solver load in run(): `sfe limits --help` stays instant
    from core.estimator.frame import LimitsFrame
    from core.estimator.pipeline import FlightState
    from core.rcam.vgamma import VGammaModel


def register(sub) -> None:
    p = sub.add_parser("limits", help="PFD limits (speed tape, VS tape, bank) for one state")
    p.add_argument("--V-mps", type=bounded(20.0, 300.0, "m/s"), required=True, help="true airspeed")
    p.add_argument("--gamma-deg", type=bounded(-30.0, 30.0, "deg"), required=True, help="flight-path angle")
    p.add_argument("--phi-deg", type=bounded(-80.0, 80.0, "deg"), default=0.0, help="bank angle (default 0)")
    p.add_argument(
        "--altitude-m",
        type=bounded(-500.0, 12000.0, "m"),
        default=0.0,
        help="ISA altitude for the density and IAS (default 0)",
    )
    p.add_argument(
        "--scenario",
        default="nominal",
        metavar="NAME|FILE",
        help="aircraft condition at the end of this scenario's events (default nominal)",
    )
    p.add_argument(
        "--at-s",
        type=bounded(0.0, 86400.0, "s"),
        default=None,
        metavar="T",
        help="evaluate the scenario's condition at time T instead",
    )
    add_aircraft_argument(p)
    p.add_argument("--json", action="store_true", help="print the sfe/limits/v1 object")
    p.set_defaults(func=run)


def trimmed_state(model: VGammaModel, V: float, gamma: float, phi: float, altitude_m: float) -> FlightState:
    """The state `sfe limits` evaluates: sideslip zero, angle of attack the trim angle
    (None where it leaves the model's alpha bounds), pitch alpha + gamma, h_dot = V sin(gamma)."""
    from core.estimator.pipeline import FlightState
    from core.rcam.trim import trim_inputs

    alpha, _ = trim_inputs(model, V, gamma, phi)
    alpha = float(alpha) if model.alpha_min <= alpha <= model.alpha_max else None
    return FlightState(
        tas_mps=V,
        altitude_m=altitude_m,
        gamma_rad=gamma,
        phi_rad=phi,
        beta_rad=0.0,
        theta_rad=None if alpha is None else alpha + gamma,
        alpha_rad=alpha,
        vs_mps=V * math.sin(gamma),
    )


def limits_for_state(
    scenario_name: str,
    V: float,
    gamma: float,
    phi: float,
    altitude_m: float,
    at_s: float | None = None,
    aircraft: str = "rcam",
) -> LimitsFrame:
    """The frame of `sfe limits` (module docstring), with the exact solve's wall time."""
    from core.estimator.envelope_manager import EnvelopeView, envelope_problem
    from core.estimator.estimate import estimate_model, oracle_estimate
    from core.estimator.pipeline import limits_frame
    from core.rcam.envelope import DEFAULT_GAMMA, DEFAULT_V, maneuvering_envelope
    from core.rcam.parameters import load_aircraft
    from core.rcam.truth.simulator import scenario_trimmed_lift
    from core.scenario import condition_at, load_scenario

    params = load_aircraft(aircraft)
    sc = load_scenario(scenario_name)
    check_scenario_aircraft(sc, params.name)
    # the RCAM's oracle lift is its truth's along its trims, as the server's oracle mode flies it
    condition = condition_at(sc, at_s)
    trimmed = scenario_trimmed_lift(sc).polar(condition) if params.name == "rcam" else None
    est = oracle_estimate(params, condition, trimmed)
    model = estimate_model(params, est, altitude_m)
    env = maneuvering_envelope(model, DEFAULT_V, DEFAULT_GAMMA, phi=phi)
    problem = envelope_problem(env)
    envelope = EnvelopeView(
        V=DEFAULT_V,
        gamma=DEFAULT_GAMMA,
        horizon_s=env.horizon_s,
        envelope=env if problem is None else None,
        source="exact",
        age_s=0.0,
        problem=problem,
    )
    frame = limits_frame(
        t_s=0.0,
        state=trimmed_state(model, V, gamma, phi, altitude_m),
        estimate=est,
        model=model,
        envelope=envelope,
        bank_amber_rad=params.bank_amber,
        scenario_name=sc.name,
        events_applied=sc.sorted_events(),
    )
    return frame.model_copy(update={"envelope_solve_s": round(float(env.solve_s), 4)})


def _bands_text(bands) -> str:
    return ", ".join(f"{lo:g}..{hi:g}" for lo, hi in bands) or "none"


def run(args) -> int:
    out = limits_for_state(
        args.scenario,
        args.V_mps,
        math.radians(args.gamma_deg),
        math.radians(args.phi_deg),
        args.altitude_m,
        args.at_s,
        args.aircraft,
    ).to_wire()
    if args.json:
        print_json(out)
        return 0
    s = out["state"]
    print(
        f"scenario {out['scenario']['name']}: V = {s['tas_mps']:g} m/s TAS ({s['ias_kt']:.1f} kt IAS), "
        f"gamma = {s['gamma_deg']:g} deg, phi = {s['phi_deg']:g} deg, status {out['status']}"
        + (f" ({'; '.join(out['status_reasons'])})" if out["status_reasons"] else "")
    )
    print(
        f"speed tape [kt IAS]  amber: {_bands_text(out['speed_tape']['amber'])}   red: {_bands_text(out['speed_tape']['red'])}"
    )
    print(
        f"VS tape [ft/min]     amber: {_bands_text(out['vs_tape']['amber'])}   red: {_bands_text(out['vs_tape']['red'])}"
    )
    pm = out["bank"]["phi_max_deg"]
    print(
        f"bank [deg]           amber: {out['bank']['amber_deg']:g}   red beyond: {'-' if pm is None else f'{pm:.1f}'}"
    )
    return 0
