from pathlib import Path
from typing import NamedTuple

import matplotlib.colors
import matplotlib.image
import numpy as np
import pytest
from matplotlib.figure import Figure
from scipy import ndimage

from core.condition import AircraftCondition
from core.rcam.parameters import load_rcam
from core.rcam.vgamma import vgamma_model
from core.runtime_env import configure_process

# as `sfe` does: before the first kernel compiles here or in a worker process the tests start
configure_process()


def pytest_configure(config):
    """Every database a test (or a server it starts) opens by default lives in a fresh folder of this
    run, never the user's ~/.cache/sfe or a store left in the working directory: a stale or foreign
    database would decide what the tests see. Set here, before collection, because
    server.commands.citation_db reads $SFE_CITATION_DB at import. The kernel cache stays shared
    (SFE_KERNEL_DIR): it holds compiled code, not results."""
    import os
    import shutil
    import tempfile

    folder = Path(tempfile.mkdtemp(prefix="sfe-tests-"))
    config.add_cleanup(lambda: shutil.rmtree(folder, ignore_errors=True))
    os.environ["SFE_DB"] = str(folder / "vgamma_db.npz")
    os.environ["SFE_CITATION_DB"] = str(folder / "citation_envelopes.zarr")
    os.environ["SFE_CITATION_PRODUCT_DB"] = str(folder / "citation_product.zarr")


# What flies a server or a runtime in real time, or drives the browser: rates, latencies and CPU per
# frame are part of what these tests assert, so they run one at a time on an otherwise idle machine
# (README's test command: `-m realtime` after the rest on every core, pytest-xdist).
REALTIME_FOLDERS = ("server", "web")
REALTIME_MODULES = ("jsbsim/test_serve_jsbsim.py", "estimator/test_frame_pipeline.py")


def pytest_collection_modifyitems(config, items):
    root = Path(__file__).parent
    for item in items:
        path = item.path.relative_to(root)
        if path.parts[0] in REALTIME_FOLDERS or path.as_posix() in REALTIME_MODULES:
            item.add_marker(pytest.mark.realtime)


@pytest.fixture(scope="session", autouse=True)
def compiled_envelope_kernels():
    """Compile (or load) the V-gamma kernels once, before any test times a solve: a first compile
    on a fresh machine takes ~30 s per kernel (`sfe serve` does the same at start, `warm_up`)."""
    from core.rcam.envelope import warm_up

    warm_up()


@pytest.fixture(scope="session")
def rcam():
    return load_rcam()


@pytest.fixture(scope="session")
def nominal(rcam):
    return vgamma_model(rcam)


@pytest.fixture(scope="session")
def iced(rcam):
    """Seed 000 Sec. 4.1.1: lift x0.8, drag x1.2."""
    return vgamma_model(rcam, AircraftCondition(lift_scale=0.8, drag_scale=1.2))


@pytest.fixture(scope="session")
def iced_stall(rcam):
    return vgamma_model(rcam, AircraftCondition(lift_scale=0.8, drag_scale=1.2, alpha_max_rad=np.radians(8.0)))


class SavedFigure(NamedTuple):
    """A figure a command saved, with its file: a plot test checks the artists (data coordinates)
    and the picture (the PNG's pixels inside an axes' box)."""

    figure: Figure
    path: Path
    dpi: float

    def image(self) -> np.ndarray:
        return matplotlib.image.imread(self.path)[..., :3]

    def to_pixel(self, ax, x, y) -> tuple[np.ndarray, np.ndarray]:
        """(row, column) in the PNG of data points (x, y) of `ax` (the file's dpi, rows downwards)."""
        scale = self.dpi / self.figure.dpi
        px = ax.transData.transform(np.column_stack([np.ravel(x), np.ravel(y)])) * scale
        return self.image().shape[0] - px[:, 1], px[:, 0]

    def _within(self, artist, rows, cols, height):
        (x0, y0), (x1, y1) = artist.get_window_extent().get_points() * (self.dpi / self.figure.dpi)
        return (cols >= x0) & (cols <= x1) & (height - rows >= y0) & (height - rows <= y1)

    def pixels(self, ax, colour, tol: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
        """(rows, columns) of the PNG pixels drawn in exactly `colour` (None: in any colour that is not
        a grey) inside `ax`'s box, outside its legend (whose handles carry the same colours)."""
        img = self.image()
        if colour is None:
            match = np.ptp(img, axis=-1) > 0.15
        else:
            match = np.all(np.abs(img - matplotlib.colors.to_rgb(colour)) <= tol, axis=-1)
        rows, cols = np.nonzero(match)
        keep = self._within(ax, rows, cols, img.shape[0])
        if ax.get_legend() is not None:
            keep &= ~self._within(ax.get_legend(), rows, cols, img.shape[0])
        return rows[keep], cols[keep]

    def drawn_box(self, ax, colour) -> np.ndarray:
        """(top, bottom, left, right) pixel of what is drawn in `colour` (see `pixels`) inside `ax`,
        over the pixels with another of that colour within 2 px: along a drawn line they follow each
        other (a thin line's exact-colour pixels may skip one), while where two other lines cross,
        antialiasing can blend a lone pixel of any colour (tab:green over tab:purple gives tab:gray
        to 0.02)."""
        rows, cols = self.pixels(ax, colour)
        lit = np.zeros(self.image().shape[:2], dtype=int)
        lit[rows, cols] = 1
        neighbours = ndimage.convolve(lit, np.ones((5, 5), dtype=int), mode="constant") - lit
        connected = neighbours[rows, cols] > 0
        rows, cols = rows[connected], cols[connected]
        assert rows.size, f"nothing drawn in {colour} inside the axes"
        return np.array([rows.min(), rows.max(), cols.min(), cols.max()])

    def data_box(self, ax, x, y) -> np.ndarray:
        """(top, bottom, left, right) pixel that data points (x, y) of `ax` span in the PNG."""
        rows, cols = self.to_pixel(ax, x, y)
        return np.array([rows.min(), rows.max(), cols.min(), cols.max()])


@pytest.fixture
def saved_figures(monkeypatch):
    """Every matplotlib figure saved during the test, in order (Figure.savefig still writes the file)."""
    saved = []
    save = Figure.savefig

    def record(fig, fname, *args, **kwargs):
        save(fig, fname, *args, **kwargs)
        saved.append(SavedFigure(fig, Path(fname), kwargs.get("dpi", fig.dpi)))

    monkeypatch.setattr(Figure, "savefig", record)
    return saved


@pytest.fixture
def identified_log(tmp_path, capsys):
    """(scenario, duration_s, seed) -> (the `sfe identify --json` object, the log's path) of the log
    `sfe simulate` writes for it, both through the CLI's own entry point."""
    import json

    from server.cli import main

    def run(scenario: str, duration_s: float, seed: int) -> tuple[dict, Path]:
        log = tmp_path / f"{scenario}.csv"
        assert (
            main(
                [
                    "simulate",
                    "--scenario",
                    scenario,
                    "--out",
                    str(log),
                    "--duration-s",
                    f"{duration_s:g}",
                    "--seed",
                    str(seed),
                ]
            )
            == 0
        )
        capsys.readouterr()
        assert main(["identify", str(log), "--json"]) == 0
        return json.loads(capsys.readouterr().out), log

    return run
