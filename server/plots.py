"""Figures for the CLI (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from core.rcam.trim import TrimEnvelope  # noqa: E402


def _shade(ax, env: TrimEnvelope, values, label, cmap):
    mesh = ax.pcolormesh(env.V, np.degrees(env.gamma), values, shading="nearest", cmap=cmap)
    ax.figure.colorbar(mesh, ax=ax, label=label)
    ax.set_xlabel("V [m/s]")
    ax.set_ylabel("gamma [deg]")


def plot_trim_envelope(path: str, env: TrimEnvelope, title: str = "Trim envelope") -> None:
    """Seed 000 Fig. 3: the trimmable (V, gamma) points shaded by thrust and by alpha."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), constrained_layout=True)
    _shade(axes[0], env, env.thrust / 1e3, "required thrust [kN]", "viridis")
    _shade(axes[1], env, np.degrees(env.alpha), "required alpha [deg]", "plasma")
    for ax in axes:
        ax.contour(env.V, np.degrees(env.gamma), env.stable.astype(float), levels=[0.5], colors="k", linewidths=0.8)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_trim_comparison(path: str, envelopes: dict[str, TrimEnvelope]) -> None:
    """Seed 000 Figs. 8 and 10: several trim envelopes overlaid (outlines and translucent fill)."""
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    colors = ["tab:blue", "tab:red", "tab:green", "tab:orange"]
    for (name, env), color in zip(envelopes.items(), colors):
        g = np.degrees(env.gamma)
        ax.contourf(env.V, g, env.trimmable.astype(float), levels=[0.5, 1.5], colors=[color], alpha=0.25)
        ax.contour(env.V, g, env.trimmable.astype(float), levels=[0.5], colors=[color])
        ax.plot([], [], color=color, label=name)
    ax.set_xlabel("V [m/s]")
    ax.set_ylabel("gamma [deg]")
    ax.legend()
    ax.set_title("Trim envelopes")
    fig.savefig(path, dpi=110)
    plt.close(fig)
