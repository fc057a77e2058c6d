"""`sfe damage`: Citation II with vertical-tail tip loss (seed 001) — damaged mass properties,
derivatives, longitudinal trim envelope and lateral sideslip trim set at one Mach and altitude."""

from __future__ import annotations

import math

import numpy as np

from core.citation.model import ALTITUDE_RANGE_M, MACH_RANGE, citation_model
from core.citation.trim import lateral_trim_set, longitudinal_trim_envelope
from server.commands.common import bounded, json_array, print_json

DERIVATIVE_LOSSES_PERCENT = np.linspace(0.0, 100.0, 21)


def register(sub) -> None:
    p = sub.add_parser("damage", help="Citation II vertical-tail loss: mass properties, derivatives, trim sets")
    p.add_argument(
        "--tail-loss",
        type=bounded(0.0, 100.0, "%"),
        required=True,
        metavar="PCT",
        help="vertical-tail tip loss, percent of the fin span (100: fin, tailplane and dorsal fin gone)",
    )
    p.add_argument("--mach", type=bounded(*MACH_RANGE, "Mach"), default=0.4, help="Mach number (default 0.4)")
    p.add_argument("--altitude-m", type=bounded(*ALTITUDE_RANGE_M, "m"), default=0.0, help="ISA altitude (default 0)")
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        default=None,
        help="derivatives vs loss, trim envelope and lateral trim controls (seed 001 Figs. 11-15, 21-24)",
    )
    p.add_argument("--json", action="store_true", help="print the sfe/damage/v1 JSON object")
    p.set_defaults(func=run)


def _masked(values, mask, scale=1.0, digits=6):
    return json_array(np.where(mask, np.asarray(values) * scale, np.nan), digits)


def _deg(x):
    return None if x is None else round(math.degrees(x), 4)


def evaluate(tail_loss: float, mach: float, altitude_m: float):
    """The damaged model, its longitudinal envelope, the nominal envelope at the same condition, and
    the lateral set at the nominal aircraft's representative trim pair (the paper's Figs. 22-24
    compare damage cases at one (alpha, theta))."""
    model = citation_model(tail_loss, mach, altitude_m)
    lon = longitudinal_trim_envelope(model)
    nominal = longitudinal_trim_envelope(citation_model(0.0, mach, altitude_m))
    pair = nominal.representative()
    lat = lateral_trim_set(model, *pair) if pair is not None else None
    return model, lon, nominal, lat


def payload(model, lon, lat) -> dict:
    mp, c = model.mass, model.condition
    rep = lon.representative()
    out = {
        "schema": "sfe/damage/v1",
        "tail_loss_percent": model.tail_loss_percent,
        "mach": c.mach,
        "altitude_m": c.altitude_m,
        "V_mps": round(c.V, 4),
        "rho_kgpm3": round(c.rho, 6),
        "mass_kg": round(mp.mass, 3),
        "J_kgm2": {"xx": round(mp.J_xx, 2), "yy": round(mp.J_yy, 2), "zz": round(mp.J_zz, 2), "zx": round(mp.J_zx, 2)},
        "x_cg_m": round(mp.x_cg, 5),
        "z_cg_m": round(mp.z_cg, 6),
        "thrust_arm_m": round(mp.thrust_arm, 6),
        "vt_tip_chord_m": None if mp.vt_tip_chord is None else round(mp.vt_tip_chord, 4),
        "derivatives": {k: round(v, 6) for k, v in model.derivatives.as_dict().items()},
        "trim": {
            "longitudinal": {
                "pseudo_trim": lon.pseudo,
                "count": lon.count,
                "alpha_deg": json_array(np.degrees(lon.alpha), 4),
                "theta_deg": json_array(np.degrees(lon.theta), 4),
                "trimmed": lon.trimmed.tolist(),
                "thrust_N": _masked(lon.thrust, lon.trimmed, digits=2),
                "flap_deg": _masked(np.degrees(lon.flap), lon.trimmed, digits=4),
                "elevator_deg": _masked(np.degrees(lon.elevator), lon.trimmed, digits=4),
                "Vdot_mps2": _masked(lon.Vdot, lon.trimmed, digits=6),
                "representative": None if rep is None else {"alpha_deg": _deg(rep[0]), "theta_deg": _deg(rep[1])},
            },
        },
    }
    if lat is not None:
        rng = lat.beta_range()
        out["trim"]["lateral"] = {
            "alpha_deg": _deg(lat.alpha),
            "theta_deg": _deg(lat.theta),
            "count": lat.count,
            "beta_deg": json_array(np.degrees(lat.beta), 4),
            "trimmed": lat.trimmed.tolist(),
            "beta_range_deg": None if rng is None else [_deg(rng[0]), _deg(rng[1])],
            "rudder_deg": _masked(np.degrees(lat.rudder), lat.trimmed, digits=4),
            "aileron_deg": _masked(np.degrees(lat.aileron), lat.trimmed, digits=4),
            "thrust_N": _masked(lat.thrust, lat.trimmed, digits=2),
        }
    return out


def plot(path: str, model, lon, nominal, lat) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = model.condition
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8), constrained_layout=True)
    # Fig. 11: derivatives against the tip loss at this flight condition
    ax = axes[0]
    rows = [citation_model(x, c.mach, c.altitude_m).derivatives for x in DERIVATIVE_LOSSES_PERCENT]
    partial = DERIVATIVE_LOSSES_PERCENT < 100.0  # 100 % also loses the tailplane: a separate point
    for name in ("Cnb", "Cnr", "CYb", "Clb", "Clr", "Cma"):
        values = np.array([getattr(d, name) for d in rows])
        (line,) = ax.plot(DERIVATIVE_LOSSES_PERCENT[partial], values[partial], marker=".", label=name)
        ax.plot(DERIVATIVE_LOSSES_PERCENT[~partial], values[~partial], "*", ms=10, color=line.get_color())
    ax.axhline(0.0, color="k", lw=0.6)
    ax.axvline(model.tail_loss_percent, color="grey", ls=":")
    ax.set(xlabel="vertical-tail tip loss [%]", ylabel="derivative [1/rad]", title="derivatives (Fig. 11, alpha = 0)")
    ax.legend(fontsize=8)
    # Figs. 12-15: trim envelope shaded by elevator (or by Vdot for the pseudo-trim)
    ax = axes[1]
    shade, label = (lon.Vdot, "Vdot [m/s^2]") if lon.pseudo else (np.degrees(lon.elevator), "elevator [deg]")
    mesh = ax.pcolormesh(
        np.degrees(lon.alpha),
        np.degrees(lon.theta),
        np.where(lon.trimmed, shade, np.nan),
        shading="nearest",
        cmap="viridis",
    )
    fig.colorbar(mesh, ax=ax, label=label)
    if model.tail_loss_percent > 0 and nominal.count:
        ax.contour(
            np.degrees(nominal.alpha),
            np.degrees(nominal.theta),
            nominal.trimmed.astype(float),
            levels=[0.5],
            colors="k",
            linewidths=0.8,
        )
        ax.plot([], [], "k-", lw=0.8, label="nominal envelope")
        ax.legend(fontsize=8, loc="upper left")
    ax.set(
        xlabel="alpha [deg]",
        ylabel="theta [deg]",
        title=f"{'pseudo-' if lon.pseudo else ''}trim envelope, {lon.count} points",
    )
    # Figs. 22-24: lateral trim controls
    ax = axes[2]
    if lat is not None and lat.count:
        beta = np.degrees(lat.beta)
        ax.plot(beta[lat.trimmed], np.degrees(lat.rudder[lat.trimmed]), "o-", label="rudder [deg]")
        ax.plot(beta[lat.trimmed], np.degrees(lat.aileron[lat.trimmed]), "s-", label="aileron [deg]")
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no trimmed sideslip", ha="center", transform=ax.transAxes)
    ax.set(
        xlabel="beta [deg]",
        ylabel="deflection [deg]",
        title=f"lateral trim set, {0 if lat is None else lat.count} points",
    )
    fig.suptitle(f"Citation II, {model.tail_loss_percent:g} % tail loss, Mach {c.mach:g}, {c.altitude_m:g} m")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def run(args) -> int:
    model, lon, nominal, lat = evaluate(args.tail_loss, args.mach, args.altitude_m)
    if args.plot:
        plot(args.plot, model, lon, nominal, lat)
    out = payload(model, lon, lat)
    if args.json:
        print_json(out)
        return 0
    mp, d = model.mass, model.derivatives
    print(
        f"Citation II, {model.tail_loss_percent:g} % vertical-tail loss, Mach {args.mach:g}, "
        f"{args.altitude_m:g} m (V = {model.condition.V:.1f} m/s)"
    )
    print(
        f"  mass {mp.mass:.1f} kg, J xx/yy/zz/zx {mp.J_xx:.0f}/{mp.J_yy:.0f}/{mp.J_zz:.0f}/{mp.J_zx:.0f} kg m^2, "
        f"x_cg {mp.x_cg:.4f} m, z_cg {mp.z_cg:.4f} m, thrust arm {mp.thrust_arm:.4f} m, "
        f"tip chord {'-' if mp.vt_tip_chord is None else f'{mp.vt_tip_chord:.3f} m'}"
    )
    print(
        "  "
        + ", ".join(
            f"{k} {getattr(d, k):+.4f}" for k in ("CYb", "Cnb", "Clb", "Cnr", "Clr", "CYr", "Cma", "Cmde", "Cndr")
        )
    )
    rep = out["trim"]["longitudinal"]["representative"]
    print(
        f"  {'pseudo-' if lon.pseudo else ''}trim envelope: {lon.count} grid points"
        + (
            ""
            if rep is None
            else f", representative alpha {rep['alpha_deg']:.2f} deg, theta {rep['theta_deg']:.2f} deg"
        )
    )
    if lat is not None:
        rng = lat.beta_range()
        print(
            f"  lateral trim set at alpha {math.degrees(lat.alpha):.2f}, theta {math.degrees(lat.theta):.2f} deg: "
            + ("empty" if rng is None else f"beta {math.degrees(rng[0]):.2f} .. {math.degrees(rng[1]):.2f} deg")
        )
    return 0
