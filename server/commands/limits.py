"""`sfe limits`: the PFD `limits` object (docs/INTERFACES.md) for one state, offline.

The envelope is an exact solve (core.rcam.envelope, its product grid) for the scenario's aircraft
condition with oracle coefficients, at the given bank angle and the ISA density of the given altitude; the state's
angle of attack is the trim angle (NaN/null where no trim exists) and sideslip is zero.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

from server.commands.common import bounded, print_json

if TYPE_CHECKING:
    from server.runtime import RuntimeConfig


def register(sub) -> None:
    p = sub.add_parser("limits", help="PFD limits (speed tape, VS tape, bank) for one state")
    p.add_argument("--V-mps", type=bounded(20.0, 300.0, "m/s"), required=True, help="true airspeed")
    p.add_argument("--gamma-deg", type=bounded(-30.0, 30.0, "deg"), required=True, help="flight-path angle")
    p.add_argument("--phi-deg", type=bounded(-80.0, 80.0, "deg"), default=0.0, help="bank angle (default 0)")
    p.add_argument("--altitude-m", type=bounded(-500.0, 12000.0, "m"), default=0.0,
                   help="ISA altitude for the density and IAS (default 0)")
    p.add_argument("--scenario", default="nominal", metavar="NAME|FILE",
                   help="aircraft condition at the end of this scenario's events (default nominal)")
    p.add_argument("--at-s", type=bounded(0.0, 86400.0, "s"), default=None, metavar="T",
                   help="evaluate the scenario's condition at time T instead")
    p.add_argument("--json", action="store_true", help="print the sfe/limits/v1 object")
    p.set_defaults(func=run)


def limits_for_state(scenario_name: str, V: float, gamma: float, phi: float, altitude_m: float,
                     at_s: float | None = None, config: RuntimeConfig | None = None) -> dict:
    """config: the server's status and tape settings (default RuntimeConfig())."""
    from core.atmosphere import density
    from core.estimator.pfd_limits import pfd_bands, trim_exists
    from core.rcam.envelope import DEFAULT_GAMMA, DEFAULT_V, maneuvering_envelope
    from core.rcam.parameters import load_rcam
    from core.rcam.trim import trim_inputs
    from core.rcam.vgamma import vgamma_model
    from core.scenario import condition_at, load_scenario
    from server.runtime import (
        RuntimeConfig,
        envelope_problem,
        frame_status,
        limits_object,
        oracle_estimate,
        state_fields,
    )
    config = RuntimeConfig() if config is None else config
    params = load_rcam()
    sc = load_scenario(scenario_name)
    if sc.aircraft != "rcam":
        raise ValueError(f"scenario {sc.name!r} is for aircraft {sc.aircraft!r}; this command needs 'rcam'")
    cond = condition_at(sc, at_s)
    est = oracle_estimate(params, cond)
    model = vgamma_model(params, cond, rho=density(altitude_m))
    Vg, gg = DEFAULT_V, DEFAULT_GAMMA
    env = maneuvering_envelope(model, Vg, gg, phi=phi)
    problem = envelope_problem(env)
    status, reasons = frame_status(trim_exists(model, Vg, gg, phi), problem is None, 0.0,
                                   config.max_envelope_age_s, True, False)
    if problem is not None:
        reasons = reasons + [problem]
    bands = pfd_bands(model, env if problem is None else None, V, gamma, phi, 0.0, altitude_m,
                      params.bank_amber, config.scales)
    alpha, _ = trim_inputs(model, V, gamma, phi)
    alpha = float(alpha) if model.alpha_min <= alpha <= model.alpha_max else None
    state = state_fields(V, altitude_m, gamma, phi, None if alpha is None else alpha + gamma, 0.0, alpha,
                         V * math.sin(gamma))
    out = limits_object(t_s=0.0, status=status, reasons=reasons, estimate=est, state=state, bands=bands,
                        envelope_source="exact", envelope_age_s=0.0, horizon_s=env.horizon_s,
                        scenario_name=sc.name, events_applied=[e.model_dump() for e in sc.sorted_events()])
    out["envelope_solve_s"] = round(float(env.solve_s), 4)
    return out


def _bands_text(bands) -> str:
    return ", ".join(f"{lo:g}..{hi:g}" for lo, hi in bands) or "none"


def run(args) -> int:
    out = limits_for_state(args.scenario, args.V_mps, math.radians(args.gamma_deg), math.radians(args.phi_deg),
                           args.altitude_m, args.at_s)
    if args.json:
        print_json(out)
        return 0
    s = out["state"]
    print(f"scenario {out['scenario']['name']}: V = {s['tas_mps']:g} m/s TAS ({s['ias_kt']:.1f} kt IAS), "
          f"gamma = {s['gamma_deg']:g} deg, phi = {s['phi_deg']:g} deg, status {out['status']}"
          + (f" ({'; '.join(out['status_reasons'])})" if out["status_reasons"] else ""))
    print(f"speed tape [kt IAS]  amber: {_bands_text(out['speed_tape']['amber'])}   red: {_bands_text(out['speed_tape']['red'])}")
    print(f"VS tape [ft/min]     amber: {_bands_text(out['vs_tape']['amber'])}   red: {_bands_text(out['vs_tape']['red'])}")
    pm = out["bank"]["phi_max_deg"]
    print(f"bank [deg]           amber: {out['bank']['amber_deg']:g}   red beyond: {'-' if pm is None else f'{pm:.1f}'}")
    return 0
