"""`sfe trim`: the closed-form trim envelope (seed 000 eq. 19, 32) on a (V, gamma) grid."""

from __future__ import annotations

import numpy as np

from core.rcam.trim import TrimEnvelope, trim_envelope
from server.commands.common import (
    add_grid_arguments,
    add_scenario_arguments,
    bounded,
    json_array,
    linspace,
    print_json,
    scenario_model,
)


def register(sub) -> None:
    p = sub.add_parser("trim", help="trim envelope on a (V, gamma) grid")
    add_scenario_arguments(p)
    p.add_argument("--phi-deg", type=bounded(-80.0, 80.0, "deg"), default=0.0, help="bank angle (default 0)")
    p.add_argument("--beta-deg", type=bounded(-30.0, 30.0, "deg"), default=0.0, help="sideslip (default 0)")
    add_grid_arguments(p, (40.0, 160.0, 121), (-15.0, 15.0, 61), "-15:15:61")
    p.add_argument("--json", action="store_true", help="print the sfe/trim/v1 JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="draw the envelope shaded by thrust and by alpha (Fig. 3)")
    p.add_argument(
        "--compare",
        metavar="SCENARIO",
        help="with --plot: overlay this scenario's envelope on --scenario's (Fig. 8, Fig. 10)",
    )
    p.set_defaults(func=run)


def envelope_for(args, scenario=None) -> tuple[str, TrimEnvelope]:
    sc, model = scenario_model(args, scenario)
    env = trim_envelope(
        model,
        linspace(args.V_mps),
        np.radians(linspace(args.gamma_deg)),
        np.radians(args.phi_deg),
        np.radians(args.beta_deg),
    )
    return sc.name, env


def run(args) -> int:
    name, env = envelope_for(args)
    if args.compare and not args.plot:
        raise ValueError("--compare needs --plot FILE.png")
    if args.plot:
        from server.plots import plot_trim_comparison, plot_trim_envelope

        if args.compare:
            other_name, other = envelope_for(args, args.compare)
            plot_trim_comparison(args.plot, {name: env, other_name: other})
        else:
            plot_trim_envelope(args.plot, env, title=f"Trim envelope, scenario {name}")
    if args.json:
        print_json(
            {
                "schema": "sfe/trim/v1",
                "scenario": name,
                "V_mps": json_array(env.V),
                "gamma_deg": json_array(np.degrees(env.gamma)),
                "trimmable": env.trimmable.tolist(),
                "stable": env.stable.tolist(),
                "thrust_N": json_array(env.thrust, 1),
                "alpha_deg": json_array(np.degrees(env.alpha), 4),
                "elevator_deg": json_array(np.degrees(env.elevator), 4),
            }
        )
    else:
        n = int(env.trimmable.sum())
        print(f"scenario {name}: {n} of {env.trimmable.size} grid points trimmable, {int(env.stable.sum())} stable")
        level = np.argmin(np.abs(env.gamma))
        ok = env.trimmable[level]
        if ok.any():
            print(
                f"level flight (gamma = {np.degrees(env.gamma[level]):.2f} deg): "
                f"V from {env.V[ok].min():.1f} to {env.V[ok].max():.1f} m/s"
            )
        if args.plot:
            print(f"plot written to {args.plot}")
    return 0
