"""The 737's trim envelope (core.rcam.trim, the reduced model with the aircraft file) against JSBSim's
own trim (core.jsbsim.trim: JSBSim's full trim, Newton where it fails) on a (V, gamma) grid across
every edge of the envelope: stall (alpha_max), alpha_min, idle and maximum thrust (issue 18).

The altitude is 3000 ft, where the aircraft file's maximum thrust is given (JSBSim's full-throttle
thrust there; it varies by -1/+6 % over the grid's speeds); the reduced model gets that
altitude's ISA density.
A JSBSim point counts as trimmable where the throttle, the elevator and the file's alpha range
hold it (what `trimmable` asks of the reduced model)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.atmosphere import density
from core.rcam.parameters import load_aircraft
from core.rcam.trim import trim_envelope
from core.rcam.vgamma import vgamma_model

pytest.importorskip("jsbsim")

from core.jsbsim.definition import new_fdm  # noqa: E402
from core.jsbsim.trim import newton_trim, trim  # noqa: E402

ALTITUDE_M = 914.4
V_MPS = np.linspace(60.0, 230.0, 18)
GAMMA_RAD = np.radians(np.linspace(-8.0, 14.0, 12))


def test_737_trim_envelope_agrees_with_jsbsim_trim():
    params = load_aircraft("737")
    ours = trim_envelope(vgamma_model(params, rho=density(ALTITUDE_M)), V_MPS, GAMMA_RAD).trimmable
    fdm = new_fdm("737", 0.01)
    points = [[trim(fdm, V, g, ALTITUDE_M) for V in V_MPS] for g in GAMMA_RAD]
    theirs = np.array([[p.within(params.alpha_min, params.alpha_max) for p in row] for row in points])
    methods = [p.method for row in points for p in row]
    disagree = [
        f"V {V_MPS[j]:.0f} m/s, gamma {math.degrees(GAMMA_RAD[i]):.0f} deg: "
        f"{'JSBSim only' if theirs[i, j] else 'reduced model only'} "
        f"(JSBSim alpha {math.degrees(points[i][j].alpha_rad):.2f} deg, throttle {points[i][j].throttle:.3f})"
        for i, j in zip(*np.nonzero(ours != theirs), strict=True)
    ]
    agreement = (ours == theirs).mean()
    print(
        f"\n{ours.size} points, trimmable: reduced model {ours.sum()}, JSBSim {theirs.sum()} "
        f"(trimmed by JSBSim {methods.count('jsbsim')}, by Newton {methods.count('newton')}, "
        f"neither {methods.count(None)}); agreement {100 * agreement:.1f} %; disagreements:\n  " + "\n  ".join(disagree)
    )
    # the grid crosses every edge: both trimmable and untrimmable points in each row and column band
    assert ours[:, 0].sum() == 0 and ours[:, -1].sum() == 0 and ours[0].sum() == 0 and ours.mean() > 0.4
    assert methods.count("newton") > 0  # points only the fallback trims
    assert agreement >= 0.95


def test_newton_fallback_trims_where_jsbsim_fails_and_the_state_holds():
    """At 85 m/s level JSBSim's trim fails; Newton's solution matches JSBSim's own where both work
    (130 m/s) and the Newton state holds in free flight (10 s: altitude within 2 m, speed 0.5 m/s)."""
    fdm = new_fdm("737", 0.01)
    at130 = trim(fdm, 130.0, 0.0, 1000.0)
    assert at130.method == "jsbsim"
    slow = trim(fdm, 85.0, 0.0, 1000.0)
    assert slow.method == "newton" and math.degrees(slow.alpha_rad) == pytest.approx(12.1, abs=1.0)
    h0, v0 = fdm["position/h-sl-meters"], fdm["velocities/vt-fps"] * 0.3048
    for _ in range(1000):
        fdm.run()
    assert fdm["position/h-sl-meters"] == pytest.approx(h0, abs=2.0)
    assert fdm["velocities/vt-fps"] * 0.3048 == pytest.approx(v0, abs=0.5)
    again = newton_trim(fdm, 130.0, 0.0, 1000.0)
    assert again.method == "newton"
    assert again.alpha_rad == pytest.approx(at130.alpha_rad, abs=1e-4)
    assert again.throttle == pytest.approx(at130.throttle, abs=1e-3)
    assert again.pitch_trim == pytest.approx(at130.pitch_trim, abs=1e-3)
