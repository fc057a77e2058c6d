"""Adaptivity (issue 4): after icing the on-line estimates reach the iced aircraft's effective
coefficients within 10 s; after a -8 deg stabilizer misalignment the moment estimates move by what
the stabilizer does to the truth. The identifier is the server's (OnlineIdentifier's defaults: 30 s
window, change detection)."""

import numpy as np
import pytest

from core.identification import OnlineIdentifier, identify_samples, truth_fit
from core.rcam.parameters import FORCE_COEFFICIENTS
from core.rcam.truth.simulator import Simulator
from core.scenario import load_scenario
from core.sensors import SAMPLE_FIELDS
from tests.core.effective import normalised_error

COL = {f: i for i, f in enumerate(SAMPLE_FIELDS)}


def _updates(rcam, rows, t_from):
    """(t, result) of a 1 Hz on-line update from t_from on."""
    ident = OnlineIdentifier(rcam)
    out = []
    for k, row in enumerate(rows):
        ident.add(row)
        t = row[COL["t_s"]]
        if (k + 1) % 100 == 0 and t >= t_from - 1e-9:
            out.append((t, ident.update()))
    return out


@pytest.mark.slow
def test_icing_estimates_reach_the_new_effective_values_within_10_s(rcam):
    scenario = load_scenario("icing")  # lift x0.8, drag x1.2 ramped over 20..30 s
    ev = next(e for e in scenario.events if e.kind == "aero_scale")
    ramp_end = ev.at_s + ev.ramp_s
    rec = Simulator(scenario, seed=0).record(70.0)
    t = rec.truth[:, COL["t_s"]]
    reached = None
    before = None
    for tu, r in _updates(rcam, rec.sensors, ev.at_s):
        if tu <= ev.at_s + 1e-9:
            before = r
        new = (t > max(ramp_end, tu - r.window_s)) & (t <= tu)  # the iced aircraft in this window
        if tu < ramp_end + 2.0:
            continue
        c_new = truth_fit(rcam, rec.truth[new], rec.CL[new], rec.CD[new])
        z = normalised_error(rcam, rec.truth[new], rec.CL[new], rec.CD[new], r)
        if reached is None and all(abs(v) < 2.0 for v in z.values()):
            reached = (tu, r, c_new)
    assert reached is not None
    t_reach, r, c_new = reached
    print(
        f"icing: within 2 sigma of the new effective values {t_reach - ramp_end:.0f} s after the ramp "
        f"ended ({t_reach - ev.at_s:.0f} s after icing began); window {r.window_s:.1f} s"
    )
    print(
        "new effective",
        dict(zip(FORCE_COEFFICIENTS, c_new.round(4))),
        "Table 1 iced",
        dict(zip(FORCE_COEFFICIENTS, (rcam.c * [1.2, 1.2, 1.2, 0.8, 0.8]).round(4))),
    )
    assert t_reach - ramp_end <= 10.0
    # the estimate really moved: once the window holds 30 s of the iced aircraft again (the
    # end of the flight; at t_reach it has just restarted at the change and its sigma is wide), lift
    # has fallen and drag risen by many sigma
    last = _updates(rcam, rec.sensors, t[-1] - 1.0)[-1][1]
    assert last.window_s == pytest.approx(30.0) and not last.adapting  # the full window again
    assert before.c[3] - last.c[3] > 10 * last.c_sigma[3]
    assert last.c[0] - before.c[0] > 5 * last.c_sigma[0]  # CD0 x1.2: 0.160 -> 0.200, sigma 0.006
    np.testing.assert_allclose(c_new[:3], 1.2 * rcam.c[:3], rtol=2e-3)  # no tail drag: exactly x1.2


def _constant_moment(result, i_h):
    """Cm0 + Cm_ih i_h and its 1-sigma: the part of eq. 10 the stabilizer moves."""
    g = np.array([1.0, 0, 0, 0, i_h, 0])
    return result.m @ g, float(np.sqrt(g @ result.m_cov @ g))


@pytest.mark.slow
def test_stabilizer_misalignment_moves_the_moment_estimates(rcam):
    scenario = load_scenario("stab_misalignment_8")  # i_h 0 -> -8 deg over 20..25 s
    ev = next(e for e in scenario.events if e.kind == "stabilizer")
    ramp_end = ev.at_s + ev.ramp_s
    rec = Simulator(scenario, seed=0).record(60.0)
    noisy = _updates(rcam, rec.sensors, ev.at_s)
    t = rec.truth[:, COL["t_s"]]
    # the noise-free fit over each update's window: the effective moment model
    exact = [(tu, identify_samples(rcam, rec.truth[(t > tu - r.window_s - 0.01) & (t <= tu)])) for tu, r in noisy]
    i_h = np.radians(ev.i_h_deg)
    k_before, _ = _constant_moment(noisy[0][1], 0.0)
    reached = None
    for (tu, r), (_, e) in zip(noisy, exact):
        if tu < ramp_end + 1.0:
            continue
        k, sk = _constant_moment(r, i_h)
        k_eff, _ = _constant_moment(e, i_h)
        rest = np.array([1, 2, 3, 5])  # Cma, Cmq, Cmde, Cm_T
        z_rest = (r.m[rest] - e.m[rest]) / r.m_sigma[rest]
        if reached is None and abs(k - k_eff) < 2 * sk and np.all(np.abs(z_rest) < 2.0):
            reached = (tu, k, sk, k_eff)
    assert reached is not None
    tu, k, sk, k_eff = reached
    shift = k - k_before
    print(
        f"stabilizer -8 deg: constant moment Cm0 + Cm_ih i_h moved {k_before:+.3f} -> {k:+.3f} "
        f"(+-{sk:.3f}; effective {k_eff:+.3f}), {tu - ramp_end:.0f} s after the ramp ended"
    )
    assert tu - ramp_end <= 10.0
    assert shift > 10 * sk
    # the shift is the stabilizer's moment Cm_ih * i_h (rcam.toml), plus the small AC->CG transfer of the tail lift
    assert shift == pytest.approx(rcam.m[4] * i_h, rel=0.1)
