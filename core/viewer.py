"""3-D envelope viewer (viser): Citation alpha-theta-q sets and the RCAM V-gamma-phi trim volume.

* Citation II (seed 001, Figs. 16-18): isosurfaces {v = 0} of the forward and backward reachable
  sets and of the trim target, interpolated from the envelope database (core/citation/database.py) at the
  tail loss, Mach, altitude and horizon picked on sliders. Without a database, one paper case (the
  corner of the paper's L: Mach 0.4, sea level, no tail loss) solved at start-up on a coarse grid in
  a low-priority background process (`start_case_solve`), at the horizon picked on a slider; the
  panel says which of the two it shows.
* RCAM (seed 000): the stable trim envelope of `core.rcam.trim.trim_envelope` swept over bank angle phi,
  a volume in (V, gamma, phi).

Isosurfaces come from scikit-image's marching cubes. Values are padded by one layer of "outside"
so that a set cut by the computational domain is drawn closed at the domain face. Scene coordinates
are the state axes in display units (deg, deg/s, m/s) divided by a per-axis scale so that the box
fills about [-1, 1]^3; labels at the box corners give the real ranges. The boxes sit side by side,
centred as a pair on the point the camera looks at (`scene_offsets`).

`viser` is imported inside `EnvelopeViewer` only, so the pure functions (meshes, volumes) need no
web stack.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from core.citation.cases import REFERENCE_ALTITUDE_M, REFERENCE_MACH, CitationCase
from core.hj.grid import Grid

if TYPE_CHECKING:
    from core.envdb.store import CaseResult

# What the Citation panel shows without a database: the corner of the paper's L at 41^3 nodes, coarse
# (the paper's grid is 100^3, Table 3) so that it is solved in seconds once its kernels are compiled
START_UP_CASE = CitationCase("longitudinal", REFERENCE_MACH, REFERENCE_ALTITUDE_M, 0.0, shape=(41, 41, 41))
COLORS = {"forward": (230, 120, 40), "backward": (60, 140, 230), "target": (40, 180, 80), "rcam": (200, 60, 160)}
CITATION_DISPLAY = (("alpha", "deg", np.degrees), ("theta", "deg", np.degrees), ("q", "deg/s", np.degrees))
RCAM_DISPLAY = (("V", "m/s", np.asarray), ("gamma", "deg", np.degrees), ("phi", "deg", np.degrees))


@dataclass(frozen=True)
class Mesh:
    vertices: np.ndarray  # (V, 3) in the grid's physical coordinates
    faces: np.ndarray  # (F, 3) int

    @property
    def empty(self) -> bool:
        return self.faces.size == 0


def isosurface(values: np.ndarray, grid: Grid, level: float = 0.0) -> Mesh:
    """Surface {values = level} of a 3-D node field; the set {values <= level} is closed at the domain
    faces (one padding layer above the level). Empty mesh when the field never crosses the level."""
    from skimage.measure import marching_cubes

    if values.ndim != 3 or values.shape != grid.shape:
        raise ValueError(f"isosurface: needs a 3-D field on the grid {grid.shape}, got {values.shape}")
    v = np.asarray(values, dtype=np.float32)
    if not (v <= level).any():
        return Mesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    pad = float(max(np.abs(v).max(), abs(level)) + 1.0)
    padded = np.pad(v, 1, constant_values=level + pad)
    verts, faces, _, _ = marching_cubes(padded, level=level, spacing=tuple(grid.spacing))
    verts = verts - grid.spacing + np.asarray(grid.lo)  # undo the padding layer
    verts = np.clip(verts, grid.lo, grid.hi)  # the closing faces sit on the domain
    return Mesh(verts, faces.astype(np.int64))


def mask_isosurface(mask: np.ndarray, grid: Grid) -> Mesh:
    """Surface of a boolean node mask (level 1/2 of its indicator, closed at the domain)."""
    return isosurface(np.where(mask, -0.5, 0.5).astype(np.float32), grid, 0.0)


@dataclass(frozen=True)
class TrimVolume:
    grid: Grid  # axes (V [m/s], gamma [rad], phi [rad])
    mask: np.ndarray  # (nV, ngamma, nphi) bool: stable trim point


def rcam_trim_volume(model, V, gamma, phi) -> TrimVolume:
    """Stable RCAM trim envelope of seed 000 Sec. 2.2 on a (V, gamma) grid for every bank angle phi."""
    from core.rcam.trim import trim_envelope

    V, gamma, phi = (np.asarray(a, dtype=float) for a in (V, gamma, phi))
    slabs = [trim_envelope(model, V, gamma, phi=float(p)).safe_trim.T for p in phi]  # (nV, ngamma) each
    return TrimVolume(Grid.from_axes(V, gamma, phi), np.stack(slabs, axis=-1))


def scene_offsets(names: list[str], spacing: float = 3.0) -> dict[str, tuple[float, float, float]]:
    """Where each box (the [-1, 1]^3 of one scene) is centred: side by side along x, `spacing` apart,
    the row centred on the origin, where the camera looks."""
    first = -0.5 * spacing * (len(names) - 1)
    return {name: (first + spacing * k, 0.0, 0.0) for k, name in enumerate(names)}


@dataclass(frozen=True)
class SolvedCase:
    """One solved Citation case (core.citation.cases.solve_citation_case) as the Citation panel's
    source: the sets at its snapshot horizons, as the database gives them at its slider values."""

    case: CitationCase
    result: CaseResult

    @property
    def grid(self) -> Grid:
        return self.result.grid

    @property
    def horizons_s(self) -> np.ndarray:
        return np.asarray(self.result.horizons_s)

    def value(self, kind: str, horizon_s: float | None = None) -> np.ndarray:
        """The target, or the forward / backward value at the snapshot nearest `horizon_s`."""
        if kind == "target":
            return self.result.target
        return getattr(self.result, kind)[int(np.argmin(np.abs(self.horizons_s - horizon_s)))]

    def label(self) -> str:
        c, n = self.case, "x".join(str(k) for k in self.result.grid.shape)
        return (
            f"one case solved at start-up: Mach {c.mach:g}, altitude {c.altitude_m:g} m, tail loss "
            f"{c.tail_loss_percent:g} %, {n} nodes (coarse; the paper's database: `sfe db build --aircraft citation`)"
        )


def _background_priority() -> None:
    os.nice(19)


def _solve_case(case: CitationCase) -> SolvedCase:
    from core.citation.cases import solve_citation_case
    from core.runtime_env import configure_process

    configure_process()
    return SolvedCase(case, solve_citation_case(case))


@dataclass(frozen=True)
class PendingCase:
    """A Citation case being solved in a background process (`start_case_solve`)."""

    case: CitationCase
    pool: ProcessPoolExecutor
    future: Future  # of a SolvedCase

    @property
    def horizons_s(self) -> np.ndarray:
        return np.linspace(0.0, self.case.horizon_s, self.case.n_outputs + 1)

    def end(self) -> None:
        """End the process, solving or not (nothing may outlive the viewer)."""
        from core.estimator.envelope_manager import end_pool

        end_pool(self.pool)


def start_case_solve(case: CitationCase = START_UP_CASE) -> PendingCase:
    """Solve `case` in a spawned process at the lowest CPU priority (it compiles the level-set kernels
    the first time on a machine), so that neither the viewer nor a display server beside it waits."""
    pool = ProcessPoolExecutor(
        max_workers=1, mp_context=multiprocessing.get_context("spawn"), initializer=_background_priority
    )
    return PendingCase(case, pool, pool.submit(_solve_case, case))


def display_vertices(vertices: np.ndarray, grid: Grid, converters) -> tuple[np.ndarray, np.ndarray]:
    """Physical -> scene coordinates: display units (e.g. deg) divided by each axis' half-span."""
    lo = np.array([c(a) for c, a in zip(converters, grid.lo)])
    hi = np.array([c(a) for c, a in zip(converters, grid.hi)])
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    shown = np.stack([c(vertices[:, k]) for k, c in enumerate(converters)], axis=1) if len(vertices) else vertices
    return (shown - centre) / half, np.stack([lo, hi])


class EnvelopeViewer:
    """The viser server with both scenes. `database`: a longitudinal `EnvelopeDatabase` or None;
    `case`: without a database, one Citation case, solved or being solved (`start_case_solve`: the
    panel shows it once it is done, `stop` ends its process); `rcam_model`: a `VGammaModel` or None."""

    def __init__(
        self,
        database=None,
        rcam_model=None,
        host: str = "127.0.0.1",
        port: int = 8081,
        rcam_V=np.linspace(45.0, 130.0, 86),
        rcam_gamma_deg=np.linspace(-10.0, 10.0, 41),
        rcam_phi_deg=np.linspace(-60.0, 60.0, 49),
        case: PendingCase | SolvedCase | None = None,
    ):
        import viser

        self.db = database
        self.case: SolvedCase | None = case if isinstance(case, SolvedCase) else None
        self.pending = case if isinstance(case, PendingCase) else None
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.meshes: dict[str, int] = {}  # scene name -> face count of what is shown
        scenes = (["citation"] if database is not None or case is not None else []) + (["rcam"] if rcam_model else [])
        self.offsets = scene_offsets(scenes)  # scene -> where its [-1, 1]^3 box is centred
        self.server.initial_camera.look_at = (0.0, 0.0, 0.0)
        self.server.initial_camera.position = (0.0, -3.0 - 2.0 * len(scenes), 2.5)
        self.status = None
        gui = self.server.gui
        if database is not None:
            self.citation_label = gui.add_markdown(
                f"**Citation II**: envelope database `{database.store.path}`, {len(database.cases)} cases"
            )
            self._citation_gui(gui, database.horizons_s, sliders=True)
        elif case is not None:
            self.citation_label = gui.add_markdown(
                "**Citation II**: solving one paper case at start-up (its kernels are compiled first, the "
                "first time on a machine)"
                if self.case is None
                else f"**Citation II**: {self.case.label()}"
            )
            self._citation_gui(gui, case.horizons_s)
        else:
            self.citation_label = gui.add_markdown(
                "**Citation II**: no longitudinal envelope database loaded "
                "(`sfe db build --aircraft citation`, then `sfe view --db PATH`)."
            )
        if rcam_model is not None:
            with gui.add_folder("RCAM V-gamma-phi trim volume"):
                self.rcam_show = gui.add_checkbox("show trim volume", True)
            self.rcam_show.on_update(lambda _: self._draw_rcam())
            self.rcam_volume = rcam_trim_volume(
                rcam_model, rcam_V, np.radians(rcam_gamma_deg), np.radians(rcam_phi_deg)
            )
            self._draw_rcam()
        if self.pending is not None:
            self.pending.future.add_done_callback(self._case_solved)
        else:
            self.update()

    # -- Citation
    def _citation_gui(self, gui, horizons_s, sliders: bool = False) -> None:
        """The panel's controls: with `sliders` the database's flight condition and tail loss too."""
        hz = np.asarray(horizons_s)[np.asarray(horizons_s) > 0]
        with gui.add_folder("Citation II alpha-theta-q"):
            if sliders:
                fcs = self.db.flight_conditions
                machs, alts = [m for m, _ in fcs], [h for _, h in fcs]
                losses = sorted({d for (_, _, d) in self.db.cases})
                self.loss = gui.add_slider("tail loss [%]", min(losses), max(losses), 1.0, min(losses))
                self.mach = gui.add_slider("Mach", min(machs), max(machs), 0.01, max(machs))
                self.altitude = gui.add_slider("altitude [m]", min(alts), max(alts), 100.0, min(alts))
            step = 0.05 if sliders else float(np.min(np.diff(np.concatenate([[0.0], hz]))))
            self.horizon = gui.add_slider(
                "horizon [s]", float(hz.min()), float(hz.max()), step, float(min(max(1.0, hz.min()), hz.max()))
            )
            self.show = {name: gui.add_checkbox(name, True) for name in ("forward", "backward", "target")}
            self.status = gui.add_markdown("")
        controls = (self.loss, self.mach, self.altitude) if sliders else ()
        for handle in (*controls, self.horizon, *self.show.values()):
            handle.on_update(lambda _: self.update())

    def _case_solved(self, future: Future) -> None:
        """The start-up case is done (the pool's thread): show it, or say why not."""
        try:
            self.case = future.result()
        except Exception as err:  # noqa: BLE001 - any failure only means no Citation sets
            self.citation_label.content = f"**Citation II**: the start-up case failed ({err})"
            return
        finally:
            self._end_pending()
        self.citation_label.content = f"**Citation II**: {self.case.label()}"
        self.update()

    def update(self) -> None:
        """Recompute the Citation isosurfaces for the slider values (also called by tests)."""
        source = self.db if self.db is not None else self.case
        if source is None:
            return
        query = (
            {}
            if self.db is None
            else dict(
                mach=float(self.mach.value),
                altitude_m=float(self.altitude.value),
                tail_loss_percent=float(self.loss.value),
            )
        )
        try:
            fields = {d: source.value(d, horizon_s=float(self.horizon.value), **query) for d in ("forward", "backward")}
            fields["target"] = source.value("target", **query)
        except ValueError as err:
            self.status.content = f"**outside the database**: {err}"
            return
        lines = []
        for name, values in fields.items():
            pct = 100.0 * np.count_nonzero(values <= 0) / values.size
            lines.append(f"{name}: {pct:.2f} % of the grid")
            self._show_mesh(
                f"/citation/{name}",
                isosurface(values, source.grid),
                source.grid,
                CITATION_DISPLAY,
                COLORS[name],
                self.show[name].value,
                0.45 if name != "target" else 0.9,
                offset=self.offsets["citation"],
            )
        self.status.content = "  \n".join(lines)

    # -- RCAM
    def _draw_rcam(self) -> None:
        vol = self.rcam_volume
        self._show_mesh(
            "/rcam/trim",
            mask_isosurface(vol.mask, vol.grid),
            vol.grid,
            RCAM_DISPLAY,
            COLORS["rcam"],
            self.rcam_show.value,
            0.8,
            offset=self.offsets["rcam"],
        )

    def _show_mesh(self, name, mesh: Mesh, grid, axes_display, color, visible, opacity, offset=(0.0, 0.0, 0.0)) -> None:
        """Add (or replace) a mesh in the scene; an empty or hidden one is removed."""
        if mesh.empty or not visible:
            if name in self.meshes:
                self.server.scene.remove_by_name(name)
            self.meshes.pop(name, None)
            return
        verts, box = display_vertices(mesh.vertices, grid, [fn for *_, fn in axes_display])
        self.server.scene.add_mesh_simple(
            name,
            (verts + np.asarray(offset)).astype(np.float32),
            mesh.faces,
            color=color,
            opacity=opacity,
            side="double",
        )
        self.meshes[name] = int(len(mesh.faces))
        root = name.rsplit("/", 1)[0]
        for k, (axis, unit, _) in enumerate(axes_display):
            end = np.zeros(3)
            end[k] = 1.05
            self.server.scene.add_label(
                f"{root}/axis_{axis}",
                f"{axis} [{box[0, k]:.0f}, {box[1, k]:.0f}] {unit}",
                position=tuple(end + np.asarray(offset)),
            )

    @property
    def port(self) -> int:
        return self.server.get_port()

    def _end_pending(self) -> None:
        pending, self.pending = self.pending, None
        if pending is not None:
            pending.end()

    def stop(self) -> None:
        self._end_pending()
        self.server.stop()
