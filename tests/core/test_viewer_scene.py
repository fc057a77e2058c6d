"""3-D viewer (core/viewer.py, `sfe view`): isosurfaces, the RCAM V-gamma-phi trim volume, the
viser scene driven by the envelope database sliders, and without a database the Citation case solved
at start-up; the boxes centred as a row on the point the camera looks at."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from itertools import pairwise

import httpx
import numpy as np
import pytest

from core.citation.database import open_database
from core.envdb.build import build
from core.envdb.store import EnvelopeStore
from core.hj.grid import Grid
from core.rcam.parameters import load_rcam
from core.rcam.trim import trim_envelope
from core.rcam.vgamma import vgamma_model
from core.viewer import (
    START_UP_CASE,
    EnvelopeViewer,
    SolvedCase,
    isosurface,
    mask_isosurface,
    rcam_trim_volume,
    scene_offsets,
    start_case_solve,
)

SMALL_RCAM = dict(
    rcam_V=np.linspace(45, 130, 35), rcam_gamma_deg=np.linspace(-10, 10, 21), rcam_phi_deg=np.linspace(-60, 60, 25)
)


def radius(mach, altitude_m, loss):
    return 0.2 + 1.0 * (mach - 0.2) - 1e-5 * altitude_m - 2e-5 * loss**2


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_isosurface_of_a_ball_lies_on_the_sphere():
    grid = Grid((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0), (41, 41, 41))
    x, y, z = grid.states()
    mesh = isosurface(np.sqrt(x**2 + y**2 + z**2) - 0.6, grid)
    r = np.linalg.norm(mesh.vertices, axis=1)
    assert np.abs(r - 0.6).max() < 0.5 * grid.spacing[0]
    # closed surface: every edge is shared by exactly two triangles
    edges = np.sort(np.concatenate([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]], mesh.faces[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)


def test_set_cut_by_the_domain_is_drawn_closed_on_the_domain_face():
    grid = Grid((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (21, 21, 21))
    mask = grid.states()[0] <= 0.5  # half the box, touching five faces
    mesh = mask_isosurface(mask, grid)
    assert mesh.vertices[:, 0].min() == pytest.approx(0.0) and mesh.vertices[:, 0].max() == pytest.approx(0.5, abs=0.03)
    assert mesh.vertices[:, 1].min() == pytest.approx(0.0) and mesh.vertices[:, 1].max() == pytest.approx(1.0)


def test_rcam_trim_volume_is_the_trim_sweep_over_bank():
    model = vgamma_model(load_rcam())
    V, gamma, phi = np.linspace(45, 130, 35), np.radians(np.linspace(-10, 10, 21)), np.radians(np.linspace(-60, 60, 25))
    vol = rcam_trim_volume(model, V, gamma, phi)
    assert vol.mask.shape == (35, 21, 25)
    for k in (0, 12, 20):
        np.testing.assert_array_equal(vol.mask[:, :, k], trim_envelope(model, V, gamma, phi=phi[k]).safe_trim.T)
    np.testing.assert_array_equal(vol.mask, vol.mask[:, :, ::-1])  # lift needs cos(phi): symmetric in phi
    # banking needs more lift: the slowest trimmable speed rises with |phi| (seed 000 eq. 19)
    v_min = [V[vol.mask[:, :, k].any(axis=1)].min() for k in (12, 16, 20, 24)]
    assert all(a <= b for a, b in pairwise(v_min)) and v_min[-1] > v_min[0] + 15.0  # 1/sqrt(cos 60) = 1.41


def synthetic_3d(case):
    from core.envdb.store import CaseResult

    grid = Grid((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0), (25, 25, 25))
    x, y, z = grid.states()
    c = case.coords
    base = np.sqrt(x**2 + y**2 + z**2) - radius(c["mach"], c["altitude_m"], c["tail_loss_percent"])
    hz = np.array([0.0, 0.5, 1.0, 1.5])
    return CaseResult(
        coords={**c},
        grid=grid,
        axes=("alpha", "theta", "q"),
        units=("rad", "rad", "rad/s"),
        horizons_s=hz,
        target=base + 0.1,
        forward=np.stack([base - 0.1 * h for h in hz]),
        backward=np.stack([base - 0.2 * h for h in hz]),
    )


class Synthetic3D:
    def __init__(self, mach, altitude_m, loss):
        self.coords = {
            "motion": "longitudinal",
            "mach": float(mach),
            "altitude_m": float(altitude_m),
            "tail_loss_percent": float(loss),
        }


@pytest.fixture(scope="module")
def viewer(tmp_path_factory):
    store = EnvelopeStore(tmp_path_factory.mktemp("view") / "lon.zarr")
    cases = [Synthetic3D(m, h, d) for (m, h) in ((0.2, 0.0), (0.4, 0.0), (0.4, 10000.0)) for d in (0, 50, 100)]
    build(store, cases, synthetic_3d, scheduler="serial", progress=False)
    v = EnvelopeViewer(
        open_database("longitudinal", store),
        vgamma_model(load_rcam()),
        port=free_port(),
        rcam_V=np.linspace(45, 130, 35),
        rcam_gamma_deg=np.linspace(-10, 10, 21),
        rcam_phi_deg=np.linspace(-60, 60, 25),
    )
    yield v
    v.stop()


def test_viewer_serves_on_loopback_with_all_meshes(viewer):
    assert viewer.server.get_host() == "127.0.0.1"
    r = httpx.get(f"http://127.0.0.1:{viewer.port}/", timeout=10)
    assert r.status_code == 200 and "<html" in r.text.lower()
    assert set(viewer.meshes) == {"/citation/forward", "/citation/backward", "/citation/target", "/rcam/trim"}


def test_sliders_move_the_isosurfaces(viewer):
    viewer.loss.value, viewer.mach.value, viewer.altitude.value, viewer.horizon.value = 0.0, 0.4, 0.0, 1.0
    viewer.update()
    big = dict(viewer.meshes)
    viewer.loss.value = 100.0
    viewer.update()
    # radius shrinks with loss: the ball's surface (faces ~ r^2) shrinks too
    assert viewer.meshes["/citation/backward"] < big["/citation/backward"]
    assert "backward" in viewer.status.content
    viewer.show["forward"].value = False
    viewer.update()
    assert "/citation/forward" not in viewer.meshes
    viewer.show["forward"].value = True
    viewer.altitude.value, viewer.mach.value = 5000.0, 0.2  # off the L: plane through it, still inside
    viewer.update()
    assert "outside" not in viewer.status.content


def test_sfe_view_runs_and_rejects_a_bad_port(tmp_path):
    port = free_port()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "server.cli",
            "view",
            "--port",
            str(port),
            "--duration-s",
            "1",
            "--db",
            str(tmp_path / "none.zarr"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert f"http://127.0.0.1:{port}/" in proc.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "server.cli", "view", "--port", "80"], capture_output=True, text=True, timeout=60
    )
    assert bad.returncode == 2 and "--port" in bad.stderr


def test_scene_boxes_sit_in_a_row_centred_where_the_camera_looks():
    assert scene_offsets(["rcam"]) == {"rcam": (0.0, 0.0, 0.0)}
    both = scene_offsets(["citation", "rcam"])
    assert both == {"citation": (-1.5, 0.0, 0.0), "rcam": (1.5, 0.0, 0.0)}  # [-1, 1] boxes, a unit apart
    assert np.mean(list(both.values()), axis=0).tolist() == [0.0, 0.0, 0.0]


def test_viewer_centres_the_trim_volume_when_it_is_alone():
    """Without any Citation sets the RCAM volume is the scene: centred where the camera looks
    (and the panel says what is missing)."""
    v = EnvelopeViewer(None, vgamma_model(load_rcam()), port=free_port(), **SMALL_RCAM)
    try:
        assert set(v.meshes) == {"/rcam/trim"} and v.offsets == {"rcam": (0.0, 0.0, 0.0)}
        assert "no longitudinal envelope database" in v.citation_label.content
    finally:
        v.stop()


def test_viewer_shows_a_solved_case_without_a_database():
    """One solved case (synthetic, the Citation store's layout): its sets at the horizon slider, the
    panel labelled as the start-up case, the two boxes centred as a row."""
    case = SolvedCase(START_UP_CASE, synthetic_3d(Synthetic3D(0.4, 0.0, 0.0)))
    v = EnvelopeViewer(None, vgamma_model(load_rcam()), port=free_port(), case=case, **SMALL_RCAM)
    try:
        assert set(v.meshes) == {"/citation/forward", "/citation/backward", "/citation/target", "/rcam/trim"}
        assert v.offsets == {"citation": (-1.5, 0.0, 0.0), "rcam": (1.5, 0.0, 0.0)}
        assert "one case solved at start-up: Mach 0.4, altitude 0 m, tail loss 0 %" in v.citation_label.content
        assert not hasattr(v, "mach")  # one flight condition: no condition sliders
        v.horizon.value = 0.5
        v.update()
        small = v.meshes["/citation/backward"]
        v.horizon.value = 1.5
        v.update()
        assert v.meshes["/citation/backward"] > small  # the synthetic backward set grows with the horizon
    finally:
        v.stop()


@pytest.mark.slow
def test_viewer_solves_the_start_up_case_in_the_background():
    """`sfe view` without a Citation store: the viewer is up at once, the panel says the case is being
    solved, and the paper's corner case (41^3 nodes) is shown once its low-priority process is done;
    backward set at 1 s inside the grid, target inside the backward set (it is reached at once)."""
    v = EnvelopeViewer(None, None, port=free_port(), case=start_case_solve())
    try:
        assert "solving one paper case" in v.citation_label.content and not v.meshes
        deadline, drawn = time.monotonic() + 300.0, {"/citation/forward", "/citation/backward", "/citation/target"}
        while not drawn <= set(v.meshes) and time.monotonic() < deadline:
            time.sleep(0.5)
        assert drawn <= set(v.meshes), v.citation_label.content
        assert v.case.grid.shape == (41, 41, 41) and "41x41x41 nodes" in v.citation_label.content
        backward, target = v.case.value("backward", 1.0), v.case.value("target")
        assert 0.0 < (backward <= 0).mean() < 1.0 and not ((target <= 0) & (backward > 0)).any()
        assert v.pending is None  # its process ended
    finally:
        v.stop()
