"""The envelope cache key (core/estimator/envelope_manager.EnvelopeRequest.key) holds the posterior's
width: a narrowing posterior must replace the more conservative envelope, a steady one keep it."""

import math

import numpy as np
import pytest

from core.condition import AircraftCondition
from core.estimator.envelope_manager import (
    EXACT_WAIT_S,
    NEAR_KEY_STEPS,
    CoarseFor,
    EnvelopeManager,
    EnvelopeRequest,
)
from core.estimator.pipeline import RECONFIGURING, frame_status
from core.rcam.database import robust_scale_margins
from core.rcam.parameters import load_rcam
from core.rcam.vgamma import vgamma_model


def _request(sigma, cond=AircraftCondition(), phi=0.0, altitude_m=900.0, window_start_s=None) -> EnvelopeRequest:
    return EnvelopeRequest(
        model=vgamma_model(load_rcam(), cond),
        condition=cond,
        phi=phi,
        beta=0.0,
        sigma=sigma,
        altitude_m=altitude_m,
        window_start_s=window_start_s,
    )


def test_the_key_follows_the_robust_margins_at_their_resolution():
    # the steady 30 s window's force sigma (tests/core/test_ident_change.py: CD0 .. CLa)
    steady = np.diag([0.0035, 0.078, 0.432, 0.0028, 0.0314]) ** 2
    margins = robust_scale_margins(_request(steady).model, steady)
    # without the posterior's CDa-CDa2 correlation the drag margin is wider than the product's 0.03
    assert 0.005 < margins[0] < 0.01 and 0.1 < margins[1] < 0.2
    assert _request(steady).key != _request(None).key
    # a posterior 3x wider (a window 9x shorter, after a change) is another envelope, exact and coarse
    assert _request(9.0 * steady).key != _request(steady).key
    assert _request(9.0 * steady).coarse_key != _request(steady).coarse_key
    # a drift of sigma by 2 % (updates of a steady window) moves the drag margin by 0.003, under the
    # 0.005 step: at most one boundary crossed, two envelopes where every update would re-solve
    keys = {_request(s**2 * steady).key for s in np.linspace(1.0, 1.02, 21)}
    assert len(keys) <= 2


STEADY = np.diag([0.0035, 0.078, 0.432, 0.0028, 0.0314]) ** 2
# a configuration change (stabilizer -0.2 deg, thrust 50 %, alpha_max 12 deg) against changes of
# the estimate or of the flight (lift -5 %, 20 deg bank, +500 m) that only age the shown envelope
OTHER_AIRCRAFT = (
    AircraftCondition(i_h_rad=math.radians(-0.2)),
    AircraftCondition(thrust_max_fraction=0.5),
    AircraftCondition(alpha_max_rad=math.radians(12.0)),
)
SAME_AIRCRAFT = (
    {"cond": AircraftCondition(lift_scale=0.95)},
    {"phi": math.radians(20.0)},
    {"altitude_m": 1400.0},
    {"sigma": 9.0 * STEADY},
)


@pytest.mark.parametrize("source", ["exact", "coarse"])
def test_an_envelope_for_another_configuration_degrades_the_frame_at_once(source):
    """EnvelopeManager.view says when the shown envelope was solved for another stabilizer, thrust
    limit or alpha_max than the current request's, and frame_status turns that frame degraded with
    its own reason whatever the envelope's age; other changes only age the envelope."""
    solved_for = _request(STEADY)
    manager = EnvelopeManager(None, np.linspace(60.0, 140.0, 5), np.linspace(-0.2, 0.2, 5), 5.0, exact=False)
    key = CoarseFor.of(solved_for) if source == "coarse" else solved_for.key
    manager._show(object(), key, source, 0.0)
    manager.update(solved_for, 0.0)
    assert not manager.view(0.0).other_configuration
    for cond in OTHER_AIRCRAFT:
        if source == "coarse":  # the coarse key's steps are 4x the exact one's: -0.4 deg of stabilizer
            cond = AircraftCondition(
                i_h_rad=2.0 * cond.i_h_rad,
                thrust_max_fraction=cond.thrust_max_fraction,
                alpha_max_rad=cond.alpha_max_rad,
            )
        manager.update(_request(STEADY, cond), 0.1)
        view = manager.view(0.1)
        assert view.other_configuration, cond
        status, reasons = frame_status(True, True, view.age_s, 1.0, True, False, other_configuration=True)
        assert (status, reasons) == ("degraded", [RECONFIGURING])
    for change in SAME_AIRCRAFT:
        manager.update(_request(**({"sigma": STEADY} | change)), 0.2)
        assert not manager.view(0.2).other_configuration, change


class _CountingDatabase:
    """A database stand-in that counts its queries and answers with a valid envelope."""

    def __init__(self, V, gamma):
        from types import SimpleNamespace

        shape = (gamma.size, V.size)
        self.envelope = SimpleNamespace(
            V=V, gamma=gamma, forward_value=np.zeros(shape), backward_value=np.zeros(shape), safe=np.ones(shape, bool)
        )
        self.queries = 0

    def interpolate(self, condition, phi, sigma, rho):
        self.queries += 1
        return self.envelope


def test_an_exact_envelope_stays_up_through_small_moves_of_the_estimate():
    """Shown.near: while the lift and drag scales stay within NEAR_KEY_STEPS key steps of the shown
    exact envelope's (2 % of the lift scale: about 1 kt on the speed tape) and the posterior has not
    widened by more, it stays up until the exact solve for the moved estimate ends; the database is
    not asked. A larger move, a wider posterior or another configuration gets the database's
    envelope for the new estimate at once."""
    V, gamma = np.linspace(60.0, 140.0, 5), np.linspace(-0.2, 0.2, 5)
    db = _CountingDatabase(V, gamma)
    manager = EnvelopeManager(db, V, gamma, 5.0, exact=False)
    base = _request(STEADY, AircraftCondition(lift_scale=0.9))
    manager._show(object(), base.key, "exact", 0.0)
    step = 0.005  # one key step of a scale
    moved = _request(STEADY, AircraftCondition(lift_scale=0.9 + NEAR_KEY_STEPS * step))
    assert moved.key != base.key
    manager.update(moved, 1.0)
    assert manager.shown.source == "exact" and manager.shown.matched_wall == 1.0 and db.queries == 0
    # a posterior narrowed by any amount: the shown envelope, robust to the wider one, stays up
    wide = _request(100.0 * STEADY, AircraftCondition(lift_scale=0.9))
    assert wide.key[2] - base.key[2] > NEAR_KEY_STEPS
    manager._show(object(), wide.key, "exact", 0.0)
    manager.update(base, 1.5)
    assert manager.shown.key == wide.key and manager.shown.matched_wall == 1.5 and db.queries == 0
    for far in (
        _request(STEADY, AircraftCondition(lift_scale=0.9 + (NEAR_KEY_STEPS + 1.5) * step)),
        _request(STEADY, AircraftCondition(lift_scale=0.9, alpha_max_rad=math.radians(12.0))),
        wide,  # and a widened one gets the database's answer for it
    ):
        manager._show(object(), base.key, "exact", 0.0)
        manager.update(far, 2.0)
        assert manager.shown.source == "database" and manager.shown.key == far.key
    assert db.queries == 3


def test_a_moved_estimate_waits_for_its_exact_solve_at_most_exact_wait_s():
    """Shown.moved_within: with a live exact worker, a move of the estimate beyond Shown.near's steps
    keeps the shown exact envelope up, aged, for EXACT_WAIT_S while the exact solve runs; then the
    database answers. A widened posterior (a detected change) or another bank gets the database's
    envelope at once."""
    V, gamma = np.linspace(60.0, 140.0, 5), np.linspace(-0.2, 0.2, 5)
    db = _CountingDatabase(V, gamma)
    manager = EnvelopeManager(db, V, gamma, 5.0, exact=False)
    manager.worker_pid = 1  # a worker that has started (its pid reported)
    base = _request(STEADY, AircraftCondition(lift_scale=0.9))
    far = _request(STEADY, AircraftCondition(lift_scale=0.9 + 0.005 * (NEAR_KEY_STEPS + 2)))
    manager._show(object(), base.key, "exact", 0.0)
    for t in (1.0, 1.0 + 0.9 * EXACT_WAIT_S):
        manager.update(far, t)
        assert manager.shown.source == "exact" and db.queries == 0
        assert manager.view(t).age_s == pytest.approx(t)  # aged from when it last applied
    manager.update(far, 1.0 + 1.01 * EXACT_WAIT_S)
    assert manager.shown.source == "database" and manager.shown.key == far.key and db.queries == 1
    for other in (
        _request(100.0 * STEADY, AircraftCondition(lift_scale=0.9)),
        _request(STEADY, base.condition, phi=0.4),
    ):
        manager._show(object(), base.key, "exact", 0.0)
        manager.update(base, 2.0)  # applies: no wait pending
        manager.update(other, 2.01)
        assert manager.shown.source == "database" and manager.shown.key == other.key
    manager.worker_fault = "exact-solve worker died; restarting (attempt 1)"
    manager._show(object(), base.key, "exact", 0.0)
    manager.update(base, 3.0)
    manager.update(far, 3.01)  # no worker to wait for: the database at once
    assert manager.shown.source == "database" and db.queries == 4


def test_a_posterior_widened_within_its_window_waits_for_its_exact_solve():
    """Shown.widened_in_window: a posterior 3x wider within the same identification window (the
    short window after a change, whose width fluctuates from update to update) keeps the shown exact
    envelope up, aged, for EXACT_WAIT_S while the exact solve runs, as a moved estimate does; then
    the database answers. Widened by a restart (another window start) or before any change was
    detected (no window start): the database's answer at once."""
    V, gamma = np.linspace(60.0, 140.0, 5), np.linspace(-0.2, 0.2, 5)
    db = _CountingDatabase(V, gamma)
    manager = EnvelopeManager(db, V, gamma, 5.0, exact=False)
    manager.worker_pid = 1
    cond = AircraftCondition(lift_scale=0.9)
    base, wide = (_request(s * STEADY, cond, window_start_s=20.0) for s in (1.0, 9.0))
    assert wide.key[3] - base.key[3] > NEAR_KEY_STEPS  # the drag margin: beyond Shown.moved_within
    manager._show(object(), base.key, "exact", 0.0, 20.0)
    assert not manager.shown.moved_within(wide) and manager.shown.widened_in_window(wide)
    for t in (1.0, 1.0 + 0.9 * EXACT_WAIT_S):
        manager.update(wide, t)
        assert manager.shown.source == "exact" and manager.shown.key == base.key and db.queries == 0
    manager.update(wide, 1.0 + 1.01 * EXACT_WAIT_S)
    assert manager.shown.source == "database" and manager.shown.key == wide.key and db.queries == 1
    for window_start_s, width in ((20.5, 10.0), (None, 11.0)):  # each a key the database has not answered
        manager._show(object(), base.key, "exact", 0.0, None if window_start_s is None else 20.0)
        manager.update(base, 2.0)  # applies: no wait pending
        manager.update(_request(width * STEADY, cond, window_start_s=window_start_s), 2.01)
        assert manager.shown.source == "database", window_start_s
    assert db.queries == 3
