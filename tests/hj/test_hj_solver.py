"""Known-answer tests of the generic level-set solver (issue 3: proven before the aircraft).

Observed order of convergence p = log2(e_h / e_{h/2}) under grid refinement, errors measured in
the max norm on a band around the zero level set (where the sets are decided).
"""

import numpy as np
import pytest

from core.hj import Grid, SolverSettings, examples, sets, solve


def _grid(n, half=2.0):
    return Grid((-half, -half), (half, half), (n, n))


def _band_error(grid, numeric, exact, width=0.25):
    band = np.abs(exact) < width
    return float(np.abs(numeric - exact)[band].max())


def _orders(errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


def _capsule_distance(grid, a, b, radius):
    """Signed distance to the set of points within `radius` of the segment a-b."""
    X = np.stack(grid.states())
    a, b = np.asarray(a).reshape(2, 1, 1), np.asarray(b).reshape(2, 1, 1)
    ab = b - a
    s = np.clip(np.sum((X - a) * ab, axis=0) / np.sum(ab * ab), 0.0, 1.0)
    return np.sqrt(np.sum((X - (a + s * ab)) ** 2, axis=0)) - radius


CENTER, RADIUS = np.array([0.3, -0.2]), 0.5


@pytest.mark.parametrize(
    "scheme,order,cfl,min_order", [("weno5", 3, 0.75, 2.5), ("weno5", 3, 1.2, 2.5), ("eno2", 2, 0.75, 1.5)]
)
def test_growing_disk_converges(scheme, order, cfl, min_order):
    """|u| <= 1 reaches: disk of radius r grows to r + T; exact value |x - c| - r - T."""
    errors = []
    for n in (41, 81, 161):
        g = _grid(n)
        tube = solve(
            g,
            examples.speed_ball(grows=True),
            sets.ball(g, CENTER, RADIUS),
            0.5,
            settings=SolverSettings(scheme=scheme, order=order, cfl=cfl, dtype="float64", n_outputs=1),
        )
        errors.append(_band_error(g, tube.final, sets.ball(g, CENTER, RADIUS + 0.5)))
    assert errors[-1] < 1e-3
    assert _orders(errors).min() >= min_order, errors


def test_growing_ball_in_3d():
    """The generated kernel is n-dimensional: a 3-D ball grows to radius r + T."""
    errors = []
    for n in (21, 41):
        g = Grid((-2.0,) * 3, (2.0,) * 3, (n,) * 3)
        center = (0.3, -0.2, 0.1)
        results = {
            backend: solve(
                g,
                examples.speed_ball(True, ndim=3),
                sets.ball(g, center, 0.5),
                0.5,
                settings=SolverSettings(dtype="float64", n_outputs=1, backend=backend),
            )
            for backend in ("numba", "numpy")
        }
        np.testing.assert_allclose(results["numba"].final, results["numpy"].final, atol=1e-9)
        errors.append(_band_error(g, results["numba"].final, sets.ball(g, center, 1.0)))
    assert errors[-1] < 5e-3
    assert _orders(errors).min() >= 2.5, errors


def test_shrinking_disk_converges():
    """The adversary with |d| <= 1 shrinks the disk to radius r - T (set at T, not a tube)."""
    errors = []
    for n in (41, 81, 161):
        g = _grid(n)
        tube = solve(
            g,
            examples.speed_ball(grows=False),
            sets.ball(g, CENTER, RADIUS),
            0.15,
            settings=SolverSettings(dtype="float64", n_outputs=1, tube=False),
        )
        # band kept away from the centre, where the distance function has its kink
        errors.append(_band_error(g, tube.final, sets.ball(g, CENTER, RADIUS - 0.15), width=0.1))
    assert errors[-1] < 1e-3
    assert _orders(errors).min() >= 2.0, errors


@pytest.mark.parametrize("direction,sign", [("backward", -1.0), ("forward", 1.0)])
def test_advection_tube_converges(direction, sign):
    """dx/dt = a: backward tube = capsule from c to c - aT; forward (time reversal) c to c + aT."""
    a, T = np.array([1.0, 0.5]), 1.0
    errors = []
    for n in (41, 81, 161):
        g = _grid(n, half=2.5)
        tube = solve(
            g,
            examples.advection(a),
            sets.ball(g, CENTER, RADIUS),
            T,
            direction,
            SolverSettings(dtype="float64", n_outputs=4),
        )
        exact = _capsule_distance(g, CENTER, CENTER + sign * a * T, RADIUS)
        errors.append(_band_error(g, tube.final, exact, width=0.2))
        half_way = _capsule_distance(g, CENTER, CENTER + sign * a * T / 2, RADIUS)
        assert _band_error(g, tube.value_at(T / 2), half_way, width=0.2) < 3 * errors[-1] + 1e-3
    assert errors[-1] < 2e-3
    assert _orders(errors).min() >= 1.0, errors


def test_double_integrator_tube_boundary_converges():
    """Double integrator, target |x0| <= a: the zero crossing along x0 in every x1 row converges
    to the exact tube bounds (examples.double_integrator_tube_bounds). Only rows whose optimal
    trajectories (|x1| grows by at most u_max T) stay inside the domain are compared. The bounds
    have kinks (at x1 = -T/2, T/2), which limit the worst row to first order; the mean is second."""
    half_width, T = 0.5, 1.0
    worst, mean = [], []
    for n in (41, 81, 161):
        g = Grid((-3.0, -2.0), (3.0, 2.0), (n, n))
        target = np.abs(g.states()[0]) - half_width
        tube = solve(g, examples.double_integrator(), target, T, settings=SolverSettings(dtype="float64", n_outputs=1))
        x0, x1 = g.axes
        lower, upper = examples.double_integrator_tube_bounds(x1, half_width, T)
        errors = []
        for j in np.nonzero(np.abs(x1) <= 2.0 - T)[0]:
            v = tube.final[:, j]
            inside = np.nonzero(v <= 0)[0]
            i_lo, i_hi = inside.min(), inside.max()
            # linear zero crossings on the two sides
            lo = x0[i_lo - 1] + (x0[i_lo] - x0[i_lo - 1]) * v[i_lo - 1] / (v[i_lo - 1] - v[i_lo])
            hi = x0[i_hi] + (x0[i_hi + 1] - x0[i_hi]) * v[i_hi] / (v[i_hi] - v[i_hi + 1])
            errors += [abs(lo - lower[j]), abs(hi - upper[j])]
        worst.append(max(errors))
        mean.append(np.mean(errors))
    assert worst[-1] < 0.1 * g.spacing[0]
    assert _orders(worst).min() >= 0.8, worst
    assert _orders(mean).min() >= 1.8, mean


def test_domain_edge_does_not_invent_reachability():
    """Inflow through the left edge (dx/dt = +1) for longer than it takes to cross the domain:
    only states whose characteristic hits the disk may end up inside."""
    g = _grid(81)
    tube = solve(g, examples.advection((1.0, 0.0)), sets.ball(g, (1.2, 0.0), 0.4), 4.0)
    exact = _capsule_distance(g, (1.2, 0.0), (1.2 - 4.0, 0.0), 0.4)
    outside = exact > 2 * g.spacing.max()
    assert not np.any(tube.final[outside] <= 0.0)
    assert np.all(tube.final[exact < -2 * g.spacing.max()] <= 0.0)


@pytest.mark.parametrize("scheme,order", [("weno5", 3), ("eno2", 2), ("weno5", 1)])
def test_fused_kernel_equals_numpy_baseline(scheme, order):
    """The fused numba stage and the plain-numpy implementation are the same scheme."""
    g = Grid((-2.0, -1.5), (2.0, 1.5), (61, 57))
    target = sets.ball(g, (0.2, -0.1), 0.6)  # smooth: no exact ENO ties that round differently
    out = {}
    for backend in ("numba", "numpy"):
        out[backend] = solve(
            g,
            examples.double_integrator(),
            target,
            1.0,
            "forward",
            SolverSettings(scheme=scheme, order=order, dtype="float64", backend=backend),
        )
    assert out["numba"].steps == out["numpy"].steps
    np.testing.assert_allclose(out["numba"].values, out["numpy"].values, atol=1e-9)


def test_bad_settings_name_the_field():
    with pytest.raises(ValueError, match="scheme"):
        SolverSettings(scheme="weno3")
    with pytest.raises(ValueError, match="cfl"):
        SolverSettings(cfl=0.0)
    g = _grid(21)
    with pytest.raises(ValueError, match="direction"):
        solve(g, examples.advection((1.0, 0.0)), sets.ball(g, (0, 0), 0.5), 1.0, "sideways")


def test_stale_kernel_versions_are_pruned_with_their_numba_cache(tmp_path):
    """Other source versions of a kernel unused for a week go, with numba's cache files and their
    ahead-of-time extensions; the one in
    use, recently used versions and other kernels stay."""
    import os
    import time

    from core.hj.kernels import STALE_KERNEL_AGE_S, prune_stale_kernels

    prefix = "sfe_hj_core_reach_vgamma_vgamma_value_2d_ser"
    cache, aot = tmp_path / "__pycache__", tmp_path / "aot"
    cache.mkdir()
    aot.mkdir()
    files = {
        "current": f"{prefix}_aaaaaaaaaaaa",
        "old": f"{prefix}_bbbbbbbbbbbb",
        "recent": f"{prefix}_cccccccccccc",
        "unhashed": prefix,
        "other": "sfe_hj_core_reach_vgamma_vgamma_value_nominal_2d_ser_dddddddddddd",
    }
    for key, stem in files.items():
        (tmp_path / f"{stem}.py").write_text("# kernel")
        (cache / f"{stem}.stage_weno5-10.py311.nbi").write_text("index")
        (aot / f"{stem}__march_weno5_0123456789ab_cafe0123.so").write_text("extension")
        age = 0 if key in ("current", "recent") else 2 * STALE_KERNEL_AGE_S
        stamp = time.time() - age
        for f in (tmp_path / f"{stem}.py", cache / f"{stem}.stage_weno5-10.py311.nbi"):
            os.utime(f, (stamp, stamp))
    removed = prune_stale_kernels(tmp_path, prefix, keep=files["current"])
    assert sorted(removed) == sorted([files["old"], files["unhashed"]])
    left = sorted(p.name.split(".")[0] for p in tmp_path.glob("*.py"))
    assert left == sorted([files["current"], files["recent"], files["other"]])
    assert sorted(p.name.split(".")[0] for p in cache.iterdir()) == left
    assert sorted(p.name.split("__")[0] for p in aot.iterdir()) == left  # ahead-of-time extensions too
    os.utime(tmp_path / f"{files['current']}.py", (0, 0))  # the one in use is kept at any age
    assert prune_stale_kernels(tmp_path, prefix, keep=files["current"]) == []


AOT_CASE = dict(scheme="weno5", order=3, cfl=1.2, dtype="float32", parallel=False, band_cells=8)


def _aot_problem():
    g = Grid((-2.0, -1.5), (2.0, 1.5), (81, 77))
    return g, examples.double_integrator(), sets.ball(g, (0.2, -0.1), 0.6)


def test_ahead_of_time_kernel_is_the_jit_kernel():
    """The extension compiled ahead of time (kernels/aot.py) runs the same machine code path as
    numba's JIT of the generated module: identical values, bit for bit, in both directions."""
    g, ham, target = _aot_problem()
    for direction in ("backward", "forward"):
        aot, jit = (
            solve(g, ham, target, 1.0, direction, SolverSettings(**AOT_CASE, ahead_of_time=flag))
            for flag in (True, False)
        )
        assert aot.steps == jit.steps > 10
        assert np.array_equal(aot.values, jit.values)
        assert np.abs(aot.values - target).max() > 0.5  # it did move the set


def test_ahead_of_time_kernel_releases_the_gil():
    """solve_concurrently runs the two tubes side by side in threads: the main thread must run
    Python while an ahead-of-time kernel computes. Samples of the main thread's clock taken during
    the kernel call cover most of it; with the GIL held they could cover one switch interval at most."""
    import threading
    import time

    g, ham, target = _aot_problem()
    settings = SolverSettings(**AOT_CASE)
    solve(g, ham, target, 1.0, "backward", settings)  # built and loaded before timing
    window: list[float] = []

    def kernel():
        window.append(time.perf_counter())
        solve(g, ham, target, 8.0, "backward", settings)
        window.append(time.perf_counter())

    worker = threading.Thread(target=kernel)
    samples = []
    worker.start()
    while worker.is_alive():
        samples.append(time.perf_counter())
    worker.join()
    start, end = window
    inside = [t for t in samples if start < t < end]
    assert end - start > 0.02
    assert inside and (max(inside) - min(inside)) > 0.5 * (end - start)


def test_solve_falls_back_to_the_jit_without_an_ahead_of_time_build(tmp_path, monkeypatch, caplog):
    """A machine that cannot build the extension (no C compiler) still solves, with numba's JIT
    of the same function, and says so."""
    from core.hj.kernels import aot

    def no_compiler(*args):
        raise OSError("no C compiler")

    g, ham, target = _aot_problem()
    expected = solve(g, ham, target, 1.0, "forward", SolverSettings(**AOT_CASE, ahead_of_time=False))
    monkeypatch.setenv("SFE_KERNEL_DIR", str(tmp_path))
    monkeypatch.setattr(aot, "_build", no_compiler)
    monkeypatch.setattr(aot, "_LOADED", {})
    with caplog.at_level("WARNING", logger="core.hj.kernels.aot"):
        got = solve(g, ham, target, 1.0, "forward", SolverSettings(**AOT_CASE))
    assert np.array_equal(got.values, expected.values)
    assert "no C compiler" in caplog.text and not list(tmp_path.rglob("*.so"))
