"""Value-function database (issue 3): format round trip, interpolation of values, held-out accuracy."""

import time

import numpy as np
import pytest

from core.atmosphere import density
from core.condition import AircraftCondition
from core.rcam.database import DEFAULT_LATTICE, FORMAT, ValueDatabase
from core.rcam.envelope import maneuvering_envelope
from core.rcam.parameters import load_rcam
from core.rcam.vgamma import vgamma_model

SMALL_V, SMALL_GAMMA = np.linspace(45.0, 150.0, 41), np.linspace(-0.4, 0.4, 41)
SMALL_LATTICE = {
    "lift_scale": (0.8, 1.0),
    "drag_scale": (1.0, 1.2),
    "alpha_max_rad": tuple(np.radians((10.0, 14.5))),
    "bank_rad": (0.0, np.radians(30.0)),
}


@pytest.fixture(scope="module")
def small_db(tmp_path_factory):
    db = ValueDatabase.build(SMALL_LATTICE, SMALL_V, SMALL_GAMMA, progress=False)
    path = db.save(tmp_path_factory.mktemp("db") / "small.npz")
    return db, path


def test_round_trip_keeps_lattice_values_and_settings(small_db):
    db, path = small_db
    loaded = ValueDatabase.load(path)
    assert loaded.lattice == db.lattice
    for f in ("forward", "backward", "target", "trim"):
        assert np.array_equal(loaded.values[f], db.values[f])
    info = loaded.info()
    assert info["format"] == FORMAT and info["conditions"] == 16
    assert info["settings"]["scheme"] == "weno5" and info["target"] == "rectangle"
    with np.load(path) as z:
        assert z["forward"].shape == (2, 2, 2, 2, 41, 41)


def test_lattice_node_reproduces_the_exact_solve(small_db):
    db, _ = small_db
    cond = AircraftCondition(lift_scale=0.8, drag_scale=1.2, alpha_max_rad=np.radians(14.5))
    env = db.interpolate(cond, phi=np.radians(30.0))
    exact = maneuvering_envelope(vgamma_model(load_rcam(), cond), SMALL_V, SMALL_GAMMA, phi=np.radians(30.0))
    assert env.source == "database"
    np.testing.assert_allclose(env.backward_value, exact.backward_value, atol=1e-6)
    assert np.array_equal(env.safe, exact.safe)


def test_interpolation_takes_under_5_ms_on_the_product_grid_with_and_without_sigma():
    shape = tuple(len(v) for v in DEFAULT_LATTICE.values()) + (101, 101)
    rng = np.random.default_rng(0)
    db = ValueDatabase(
        lattice=DEFAULT_LATTICE,
        V=np.linspace(45, 150, 101),
        gamma=np.linspace(-0.4, 0.4, 101),
        values={f: rng.standard_normal(shape).astype(np.float32) for f in ("forward", "backward", "target", "trim")},
    )
    cond = AircraftCondition(lift_scale=0.83, drag_scale=1.1, alpha_max_rad=np.radians(11.0))
    best = min(_timed(db.interpolate, cond, 0.2) for _ in range(20))
    assert best < 5e-3
    # robust to a posterior (the condition and four scale corners): the display's query
    sigma = np.diag([0.006, 0.08, 0.25, 0.003, 0.02]) ** 2  # an iced aircraft's 30 s window
    best = min(_timed(db.interpolate, cond, 0.2, sigma) for _ in range(20))
    assert best < 5e-3


def _timed(f, *args):
    """CPU seconds of every thread of the process for one call (BLAS threads included; host steal
    does not inflate them)."""
    t = time.process_time()
    f(*args)
    return time.process_time() - t


def test_sea_level_density_is_the_lattice_itself(small_db):
    """ISA's sea-level density (1 + 1.5e-8 of the parameter file's) keeps an edge node inside."""
    db, _ = small_db
    cond = AircraftCondition(lift_scale=1.0, drag_scale=1.0)
    at_rho0 = db.interpolate(cond)
    np.testing.assert_allclose(db.interpolate(cond, rho=density(0.0)).backward_value, at_rho0.backward_value, atol=1e-5)


def test_outside_the_lattice_names_the_field(small_db):
    db, _ = small_db
    with pytest.raises(ValueError, match="lift_scale"):
        db.interpolate(AircraftCondition(lift_scale=0.5))
    with pytest.raises(ValueError, match="i_h_rad"):
        db.interpolate(AircraftCondition(i_h_rad=-0.1))


def _cell_around(point):
    """The 2 x 2 x 2 x 2 cell of the default lattice that holds a point (same spacing as the product)."""
    lattice = {}
    for name, nodes in DEFAULT_LATTICE.items():
        i = int(np.searchsorted(nodes, point[name]) - 1)
        lattice[name] = (nodes[i], nodes[i + 1])
    return lattice


HELD_OUT = [  # cell centres and an off-centre point, none on a lattice node
    {"lift_scale": 0.825, "drag_scale": 1.075, "alpha_max_rad": np.radians(11.375), "bank_rad": np.radians(15.0)},
    {"lift_scale": 0.93, "drag_scale": 1.2, "alpha_max_rad": np.radians(13.0), "bank_rad": np.radians(37.0)},
]


@pytest.mark.slow
@pytest.mark.parametrize("point", HELD_OUT)
def test_held_out_condition_disagrees_in_at_most_2_percent_of_cells(point):
    """Interpolated vs exact: cells that disagree, in % of the exact set (seed 001 Tables 7-8)."""
    db = ValueDatabase.build(_cell_around(point), progress=False)
    cond = AircraftCondition(
        lift_scale=point["lift_scale"], drag_scale=point["drag_scale"], alpha_max_rad=point["alpha_max_rad"]
    )
    env = db.interpolate(cond, phi=point["bank_rad"])
    exact = maneuvering_envelope(vgamma_model(load_rcam(), cond), phi=point["bank_rad"])
    report = {
        k: 100.0 * (getattr(env, k) ^ getattr(exact, k)).sum() / getattr(exact, k).sum()
        for k in ("forward", "backward", "safe", "trim", "target")
    }
    print("held-out disagreement [% of exact set]:", {k: round(v, 2) for k, v in report.items()})
    for key in ("forward", "backward", "safe"):
        assert report[key] <= 2.0, (key, report)
