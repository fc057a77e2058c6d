"""`sfe envelope`: trim, forward, backward and safe sets over a horizon (seed 000 Sec. 2.3, Fig. 9).

A set that reaches the edge of the (V, gamma) grid may go on beyond it: the grid cut it off, so
its extent there is the grid's, not the aircraft's. The command then warns on stderr and says so
in its JSON (`touches_grid_edge`, `warnings`)."""

from __future__ import annotations

import sys

import numpy as np

from core.rcam.envelope import TARGETS, ManeuveringEnvelope, maneuvering_envelope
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
    p = sub.add_parser("envelope", help="5 s forward/backward reachable sets and the safe envelope")
    add_scenario_arguments(p)
    p.add_argument("--horizon-s", type=bounded(0.1, 60.0, "s"), default=5.0, help="time horizon (default 5)")
    add_grid_arguments(
        p, (45.0, 150.0, 101), (-22.918311805232928, 22.918311805232928, 101), "-0.4:0.4 rad, 101 points"
    )
    p.add_argument("--phi-deg", type=bounded(-80.0, 80.0, "deg"), default=0.0, help="bank angle (default 0)")
    p.add_argument(
        "--target",
        choices=TARGETS,
        default="rectangle",
        help="largest rectangle inscribed in the trim envelope (paper, default) or the trim envelope",
    )
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        help="draw trim, forward, backward and safe sets: nominal and the scenario side by side (Fig. 9)",
    )
    p.add_argument(
        "--compare",
        metavar="SCENARIO",
        default="nominal",
        help="with --plot: the left-hand reference panel (default nominal)",
    )
    p.add_argument("--json", action="store_true", help="print the sfe/envelope/v1 JSON object")
    p.set_defaults(func=run)


def envelope_for(args, scenario=None) -> tuple[str, ManeuveringEnvelope]:
    sc, model = scenario_model(args, scenario)
    V, gamma = linspace(args.V_mps), np.radians(linspace(args.gamma_deg))
    for name, axis in (("--V-mps", V), ("--gamma-deg", gamma)):
        if axis.size < 7:
            raise ValueError(f"{name}: needs N >= 7 grid points for the WENO5 stencil")
    if V.min() <= 0:
        raise ValueError(f"--V-mps: airspeeds must be > 0 m/s, got {V.min():g}")
    if np.abs(gamma).max() >= np.radians(89.0):
        raise ValueError("--gamma-deg: must lie within [-89, 89] deg")
    env = maneuvering_envelope(
        model, V, gamma, phi=np.radians(args.phi_deg), horizon_s=args.horizon_s, target=args.target
    )
    return sc.name, env


SETS = ("trim", "target", "backward", "forward", "safe")


def grid_edges_touched(mask: np.ndarray) -> list[str]:
    """The grid edges a set's mask (rows gamma, columns V) reaches: V_min, V_max, gamma_min, gamma_max."""
    m = np.asarray(mask, dtype=bool)
    sides = {"V_min": m[:, 0], "V_max": m[:, -1], "gamma_min": m[0], "gamma_max": m[-1]}
    return [name for name, side in sides.items() if side.any()]


def edge_warnings(env: ManeuveringEnvelope) -> tuple[dict[str, bool], list[str]]:
    """({set: touches an edge}, one warning per set that does, naming the edges and their values)."""
    value = {
        "V_min": f"V = {env.V[0]:g} m/s",
        "V_max": f"V = {env.V[-1]:g} m/s",
        "gamma_min": f"gamma = {np.degrees(env.gamma[0]):.1f} deg",
        "gamma_max": f"gamma = {np.degrees(env.gamma[-1]):.1f} deg",
    }
    touches, warnings = {}, []
    for key in SETS:
        edges = grid_edges_touched(getattr(env, key))
        touches[key] = bool(edges)
        if edges:
            warnings.append(
                f"{key} set touches the grid edge at {', '.join(value[e] for e in edges)}: it may "
                "extend beyond the grid (widen --V-mps / --gamma-deg)"
            )
    return touches, warnings


def plot_envelopes(path: str, envelopes: dict[str, ManeuveringEnvelope]) -> None:
    """Seed 000 Fig. 9: per panel the trim envelope, target, forward, backward and safe sets."""
    from matplotlib.lines import Line2D

    from server.plots import plt

    fig, axes = plt.subplots(
        1, len(envelopes), figsize=(6.5 * len(envelopes), 5), squeeze=False, constrained_layout=True, sharey=True
    )
    layers = [
        ("backward", "tab:orange", 0.20),
        ("forward", "tab:green", 0.20),
        ("safe", "tab:purple", 0.25),
        ("trim", "tab:gray", 0.35),
        ("target", "tab:blue", 0.0),
    ]
    for ax, (name, env) in zip(axes[0], envelopes.items(), strict=True):
        g = np.degrees(env.gamma)
        # zero contours of the value functions (sub-cell boundaries), not of the node masks
        fields = {
            "backward": env.backward_value,
            "forward": env.forward_value,
            "safe": np.maximum(env.backward_value, env.forward_value),
            "trim": env.trim_value,
            "target": env.target_value,
        }
        for key, color, alpha in layers:
            value = fields[key] if fields[key] is not None else 0.5 - getattr(env, key).astype(float)
            if alpha:
                ax.contourf(env.V, g, value, levels=[value.min() - 1.0, 0.0], colors=[color], alpha=alpha)
            ax.contour(env.V, g, value, levels=[0.0], colors=[color], linewidths=2.0 if key == "target" else 1.2)
        ax.set_title(f"{name}: {env.horizon_s:g} s envelope")
        ax.set_xlabel("V [m/s]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("gamma [deg]")
    handles = [Line2D([], [], color=c, lw=2, label=k) for k, c, _ in layers]
    axes[0][-1].legend(handles=handles, loc="lower right")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(args) -> int:
    name, env = envelope_for(args)
    if args.plot:
        panels = {name: env}
        if args.compare != name:
            ref_name, ref = envelope_for(args, args.compare)
            panels = {ref_name: ref, name: env}
        plot_envelopes(args.plot, panels)
    touches, warnings = edge_warnings(env)
    for text in warnings:
        print(f"sfe envelope: warning: {text}", file=sys.stderr)
    if args.json:
        print_json(
            {
                "schema": "sfe/envelope/v1",
                "scenario": name,
                "V_mps": json_array(env.V),
                "gamma_deg": json_array(np.degrees(env.gamma)),
                "target": env.target.tolist(),
                "trim": env.trim.tolist(),
                "forward": env.forward.tolist(),
                "backward": env.backward.tolist(),
                "safe": env.safe.tolist(),
                "horizon_s": env.horizon_s,
                "solve_s": round(env.solve_s, 4),
                "touches_grid_edge": touches,
                "warnings": warnings,
            }
        )
    else:
        V, G = np.meshgrid(env.V, np.degrees(env.gamma))
        print(
            f"scenario {name}: {env.horizon_s:g} s envelope on {env.V.size} x {env.gamma.size} grid, "
            f"solved in {env.solve_s:.3f} s"
        )
        for key in SETS:
            m = getattr(env, key)
            extent = (
                f"V {V[m].min():.1f}..{V[m].max():.1f} m/s, gamma {G[m].min():.1f}..{G[m].max():.1f} deg"
                if m.any()
                else "empty"
            )
            print(
                f"  {key:9s} {100 * m.mean():5.1f} % of grid, {extent}"
                + (" (cut off by the grid edge)" if touches[key] else "")
            )
        if args.plot:
            print(f"plot written to {args.plot}")
    return 0
