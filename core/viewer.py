"""3-D envelope viewer (viser): Citation alpha-theta-q sets and the RCAM V-gamma-phi trim volume.

* Citation II (seed 001, Figs. 16-18): isosurfaces {v = 0} of the forward and backward reachable
  sets and of the trim target, interpolated from the envelope database (core/citation/database.py) at the
  tail loss, Mach, altitude and horizon picked on sliders.
* RCAM (seed 000): the stable trim envelope of `core.rcam.trim.trim_envelope` swept over bank angle phi,
  a volume in (V, gamma, phi).

Isosurfaces come from scikit-image's marching cubes. Values are padded by one layer of "outside"
so that a set cut by the computational domain is drawn closed at the domain face. Scene coordinates
are the state axes in display units (deg, deg/s, m/s) divided by a per-axis scale so that the box
fills about [-1, 1]^3; labels at the box corners give the real ranges.

`viser` is imported inside `EnvelopeViewer` only, so the pure functions (meshes, volumes) need no
web stack.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.hj.grid import Grid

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


def display_vertices(vertices: np.ndarray, grid: Grid, converters) -> tuple[np.ndarray, np.ndarray]:
    """Physical -> scene coordinates: display units (e.g. deg) divided by each axis' half-span."""
    lo = np.array([c(a) for c, a in zip(converters, grid.lo)])
    hi = np.array([c(a) for c, a in zip(converters, grid.hi)])
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    shown = np.stack([c(vertices[:, k]) for k, c in enumerate(converters)], axis=1) if len(vertices) else vertices
    return (shown - centre) / half, np.stack([lo, hi])


class EnvelopeViewer:
    """The viser server with both scenes. `database`: a longitudinal `EnvelopeDatabase` or None;
    `rcam_model`: a `VGammaModel` or None."""

    def __init__(
        self,
        database=None,
        rcam_model=None,
        host: str = "127.0.0.1",
        port: int = 8081,
        rcam_V=np.linspace(45.0, 130.0, 86),
        rcam_gamma_deg=np.linspace(-10.0, 10.0, 41),
        rcam_phi_deg=np.linspace(-60.0, 60.0, 49),
    ):
        import viser

        self.db = database
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.meshes: dict[str, int] = {}  # scene name -> face count of what is shown
        self.offsets: dict[str, tuple] = {}  # scene name -> where its [-1, 1]^3 box is centred
        self.status = None
        gui = self.server.gui
        if database is not None:
            self._citation_gui(gui)
        else:
            gui.add_markdown(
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
        if database is not None:
            self.update()

    # -- Citation
    def _citation_gui(self, gui) -> None:
        fcs = self.db.flight_conditions
        machs = [m for m, _ in fcs]
        alts = [h for _, h in fcs]
        losses = sorted({d for (_, _, d) in self.db.cases})
        hz = self.db.horizons_s[self.db.horizons_s > 0]
        with gui.add_folder("Citation II alpha-theta-q"):
            self.loss = gui.add_slider("tail loss [%]", min(losses), max(losses), 1.0, min(losses))
            self.mach = gui.add_slider("Mach", min(machs), max(machs), 0.01, max(machs))
            self.altitude = gui.add_slider("altitude [m]", min(alts), max(alts), 100.0, min(alts))
            self.horizon = gui.add_slider(
                "horizon [s]", float(hz.min()), float(hz.max()), 0.05, float(min(max(1.0, hz.min()), hz.max()))
            )
            self.show = {name: gui.add_checkbox(name, True) for name in ("forward", "backward", "target")}
            self.status = gui.add_markdown("")
        for handle in (self.loss, self.mach, self.altitude, self.horizon, *self.show.values()):
            handle.on_update(lambda _: self.update())

    def update(self) -> None:
        """Recompute the Citation isosurfaces for the slider values (also called by tests)."""
        query = dict(
            mach=float(self.mach.value), altitude_m=float(self.altitude.value), tail_loss_percent=float(self.loss.value)
        )
        try:
            fields = {
                d: self.db.value(d, horizon_s=float(self.horizon.value), **query) for d in ("forward", "backward")
            }
            fields["target"] = self.db.value("target", **query)
        except ValueError as err:
            self.status.content = f"**outside the database**: {err}"
            return
        lines = []
        for name, values in fields.items():
            pct = 100.0 * np.count_nonzero(values <= 0) / values.size
            lines.append(f"{name}: {pct:.2f} % of the grid")
            self._show_mesh(
                f"/citation/{name}",
                isosurface(values, self.db.grid),
                self.db.grid,
                CITATION_DISPLAY,
                COLORS[name],
                self.show[name].value,
                0.45 if name != "target" else 0.9,
            )
        self.status.content = "  \n".join(lines)

    # -- RCAM
    def _draw_rcam(self) -> None:
        vol = self.rcam_volume
        # beside the Citation box when both are shown, at the scene's centre (where the camera looks) alone
        offset = (3.0, 0.0, 0.0) if self.db is not None else (0.0, 0.0, 0.0)
        self._show_mesh(
            "/rcam/trim",
            mask_isosurface(vol.mask, vol.grid),
            vol.grid,
            RCAM_DISPLAY,
            COLORS["rcam"],
            self.rcam_show.value,
            0.8,
            offset=offset,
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
        self.offsets[name] = tuple(offset)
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

    def stop(self) -> None:
        self.server.stop()
