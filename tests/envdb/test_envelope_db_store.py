"""Envelope store (Zarr layout, lazy reads, resumability) and the interpolation weights of the
envelope database (core/envdb/store.py, core/envdb/build.py, core/envdb/interpolate.py)."""

from __future__ import annotations

import numpy as np
import pytest

from core.envdb.build import build
from core.envdb.interpolate import EnvelopeDatabase, Method, polynomial_weights
from core.envdb.store import SCHEMA, CaseResult, EnvelopeStore, case_id
from core.hj.grid import Grid


class SyntheticCase:
    """A case whose value function is known in closed form: v = |x| - r(mach, altitude, loss) - tau."""

    def __init__(self, mach, altitude_m, loss):
        self.coords = {
            "motion": "synthetic",
            "mach": float(mach),
            "altitude_m": float(altitude_m),
            "tail_loss_percent": float(loss),
        }


def radius(mach, altitude_m, loss):
    return 0.2 + 1.0 * (mach - 0.2) - 1e-5 * altitude_m - 2e-5 * loss**2


def synthetic_case(case) -> CaseResult:
    grid = Grid((-1.0, -1.0), (1.0, 1.0), (41, 41))
    x, y = grid.states()
    c = case.coords
    r = radius(c["mach"], c["altitude_m"], c["tail_loss_percent"])
    base = np.sqrt(x**2 + y**2) - r
    horizons = np.array([0.0, 0.25, 0.5])
    return CaseResult(
        coords=c,
        grid=grid,
        axes=("x", "y"),
        units=("m", "m"),
        horizons_s=horizons,
        target=base,
        forward=np.stack([base - h for h in horizons]),
        backward=np.stack([base - 2 * h for h in horizons]),
        solver={"scheme": "closed form"},
        metadata={"r": r},
    )


PAPER_LIKE = [(0.2, 0.0), (0.3, 0.0), (0.4, 0.0), (0.4, 5000.0), (0.4, 10000.0)]
PAPER_CORNER = (0.4, 0.0)


@pytest.fixture(scope="module")
def synthetic_store(tmp_path_factory):
    store = EnvelopeStore(tmp_path_factory.mktemp("db") / "synthetic.zarr")
    cases = [SyntheticCase(m, h, d) for (m, h) in PAPER_LIKE for d in (0, 25, 50, 75, 100)]
    report = build(store, cases, synthetic_case, scheduler="serial", progress=False)
    assert len(report.computed) == 25 and not report.skipped
    return store


def test_store_layout_and_lazy_arrays(synthetic_store):
    import zarr

    root = zarr.open_group(str(synthetic_store.path), mode="r")
    assert root.attrs["schema"] == SCHEMA
    cid = case_id({"motion": "synthetic", "mach": 0.3, "altitude_m": 0.0, "tail_loss_percent": 50.0})
    stored = synthetic_store.read(cid)
    assert stored.attrs["complete"] is True
    assert stored.attrs["grid"]["shape"] == [41, 41] and stored.attrs["grid"]["axes"] == ["x", "y"]
    assert stored.attrs["horizons_s"] == [0.0, 0.25, 0.5]
    dist = stored.array("backward_distance")[1]
    inside = synthetic_case(SyntheticCase(0.3, 0.0, 50.0)).backward[1] <= 0
    assert np.all(dist[inside] < 0) and np.all(dist[~inside] > 0)
    fwd = stored.array("forward")
    assert isinstance(fwd, zarr.Array) and fwd.shape == (3, 41, 41) and fwd.chunks[0] == 1
    expected = synthetic_case(SyntheticCase(0.3, 0.0, 50.0))
    np.testing.assert_allclose(fwd[2], expected.forward[2], atol=1e-6)
    assert stored.percent_inside("backward") == pytest.approx(expected.percent_inside("backward"))


def test_unfinished_case_is_recomputed_and_finished_ones_are_not(tmp_path):
    store = EnvelopeStore(tmp_path / "resume.zarr")
    cases = [SyntheticCase(m, 0.0, 0.0) for m in (0.2, 0.3, 0.4)]
    build(store, cases[:2], synthetic_case, scheduler="serial", progress=False)
    # an interrupted write: arrays there, `complete` never set
    group = store.root["cases"].require_group(case_id(cases[2].coords))
    group.attrs["complete"] = False
    assert not store.has(case_id(cases[2].coords))
    report = build(store, cases, synthetic_case, scheduler="serial", progress=False)
    assert report.computed == [case_id(cases[2].coords)]
    assert sorted(report.skipped) == sorted(case_id(c.coords) for c in cases[:2])
    assert len(store.case_ids()) == 3


def test_polynomial_weights_reproduce_polynomials():
    nodes = [0.0, 25.0, 50.0, 75.0, 100.0]
    quad = lambda x: 3.0 - 0.04 * x + 2e-4 * x**2  # noqa: E731
    for x in (0.0, 10.0, 40.0, 60.0, 99.0):
        for mode in ("local", "fit"):
            w = polynomial_weights(nodes, x, 2, mode)
            assert w.sum() == pytest.approx(1.0)
            assert w @ quad(np.array(nodes)) == pytest.approx(quad(x), rel=1e-12)
    # local linear: only the bracketing nodes
    w = polynomial_weights([0.2, 0.3, 0.4], 0.35, 1, "local")
    np.testing.assert_allclose(w, [0.0, 0.5, 0.5])
    # a least-squares line through non-collinear data is not an interpolant
    y = np.array([1.0, 3.0, 2.0])
    assert polynomial_weights([0.2, 0.3, 0.4], 0.3, 1, "fit") @ y == pytest.approx(2.0)


def test_flight_condition_weights_follow_the_L_of_the_paper(synthetic_store):
    db = EnvelopeDatabase(synthetic_store, "synthetic", corner=PAPER_CORNER)
    w = db.weights(0.35, 0.0, 0.0, Method(mode="local"))
    assert w == pytest.approx({(0.3, 0.0, 0.0): 0.5, (0.4, 0.0, 0.0): 0.5})
    w = db.weights(0.4, 7500.0, 0.0, Method(mode="local"))
    assert w == pytest.approx({(0.4, 5000.0, 0.0): 0.5, (0.4, 10000.0, 0.0): 0.5})
    # off both lines: the plane through the L (corner subtracted), still an affine combination
    w = db.weights(0.3, 5000.0, 50.0, Method(mode="local"))
    assert sum(w.values()) == pytest.approx(1.0)
    assert w[(0.4, 0.0, 50.0)] == pytest.approx(-1.0)
    with pytest.raises(ValueError, match="mach 0.45 is outside the database range"):
        db.weights(0.45, 0.0, 0.0)
    with pytest.raises(ValueError, match="tail_loss_percent"):
        db.weights(0.4, 0.0, 110.0)


def test_the_corner_of_the_L_is_the_callers(tmp_path):
    """The interpolator knows no aircraft: the same plane through an L with its corner at Mach 0.2."""
    store = EnvelopeStore(tmp_path / "corner.zarr")
    lattice = [(0.2, 0.0), (0.3, 0.0), (0.4, 0.0), (0.2, 5000.0), (0.2, 10000.0)]
    build(store, [SyntheticCase(m, h, 0.0) for (m, h) in lattice], synthetic_case, scheduler="serial", progress=False)
    db = EnvelopeDatabase(store, "synthetic", corner=(0.2, 0.0))
    w = db.weights(0.3, 5000.0, 0.0, Method(mode="local"))
    assert w == pytest.approx({(0.3, 0.0, 0.0): 1.0, (0.2, 5000.0, 0.0): 1.0, (0.2, 0.0, 0.0): -1.0})
    direct = synthetic_case(SyntheticCase(0.3, 5000.0, 0.0))
    np.testing.assert_allclose(
        db.value("forward", 0.3, 5000.0, 0.0, 0.25, source="value"), direct.forward[1], atol=2e-5
    )
    # the paper's corner on this lattice: Mach 0.4 has no altitude line
    with pytest.raises(ValueError, match=r"altitude_m 5000 is outside the database range \[0, 0\]"):
        EnvelopeDatabase(store, "synthetic", corner=PAPER_CORNER).weights(0.4, 5000.0, 0.0)
    with pytest.raises(ValueError, match="lacks the reference condition Mach 0.25 at 0 m"):
        EnvelopeDatabase(store, "synthetic", corner=(0.25, 0.0)).weights(0.3, 5000.0, 0.0)


def test_interpolation_is_exact_for_the_model_it_assumes(synthetic_store):
    """v is linear in Mach and altitude and quadratic in loss here, so linear x quadratic
    interpolation of the value functions reproduces the directly computed one to round-off."""
    db = EnvelopeDatabase(synthetic_store, "synthetic", corner=PAPER_CORNER)
    for mach, alt, loss, hz in ((0.35, 0.0, 40.0, 0.5), (0.4, 7500.0, 60.0, 0.25), (0.25, 2500.0, 10.0, 0.4)):
        direct = synthetic_case(SyntheticCase(mach, alt, loss))
        hi = np.searchsorted(direct.horizons_s, hz)
        f = (hz - direct.horizons_s[hi - 1]) / (direct.horizons_s[hi] - direct.horizons_s[hi - 1])
        want = (1 - f) * direct.backward[hi - 1] + f * direct.backward[hi]
        got = db.value("backward", mach, alt, loss, hz, Method(damage_degree=2), source="value")
        np.testing.assert_allclose(got, want, atol=2e-5)
        point = np.array([[0.31], [-0.2]])
        assert db.value_at("backward", point, mach, alt, loss, hz, source="value")[0] == pytest.approx(
            direct.grid.interpolate(want, point)[0], abs=2e-5
        )
