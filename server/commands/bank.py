"""`sfe bank`: maximum bank angle of seed 000 eq. 29, uncapped and capped at 35 deg."""

from __future__ import annotations

from server.commands.common import add_scenario_arguments, bounded, print_json, scenario_model


def register(sub) -> None:
    p = sub.add_parser("bank", help="maximum bank angle (eq. 29)")
    p.add_argument("--V-mps", type=bounded(20.0, 300.0, "m/s"), required=True, help="true airspeed")
    p.add_argument("--gamma-deg", type=bounded(-30.0, 30.0, "deg"), default=0.0, help="flight-path angle")
    add_scenario_arguments(p)
    p.add_argument("--json", action="store_true", help="print the sfe/bank/v1 JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from core.rcam.bank import max_bank_angle

    sc, model = scenario_model(args)
    phi, capped = max_bank_angle(model, args.V_mps, np.radians(args.gamma_deg))
    if args.json:
        print_json(
            {
                "schema": "sfe/bank/v1",
                "scenario": sc.name,
                "V_mps": args.V_mps,
                "gamma_deg": args.gamma_deg,
                "phi_max_deg": round(float(np.degrees(phi)), 4),
                "phi_max_capped_deg": round(float(np.degrees(capped)), 4),
            }
        )
    else:
        print(
            f"scenario {sc.name}, V = {args.V_mps:g} m/s, gamma = {args.gamma_deg:g} deg: "
            f"phi_max = {np.degrees(phi):.1f} deg (capped: {np.degrees(capped):.1f} deg)"
        )
    return 0
