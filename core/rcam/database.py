"""Value-function database over a lattice of aircraft conditions (the database idea of seed 001,
Zhang et al.; literature 5), used here for the V-gamma manoeuvring envelope.

For every lattice node (lift scale, drag scale, alpha_max, |bank|) the exact solver
(core/rcam/envelope.py) gives the forward and backward tube values, the target function and the signed
distance of the trim envelope. A condition between nodes gets the multilinear blend of those *value
functions* over the 16 surrounding nodes; its sets are the zero sub-level sets of the blends. (Masks
blended and thresholded would jump a whole cell at a time; values move their zero crossing
continuously.)

On-disk format (`.npz`, numpy's zip of arrays; `format` = "sfe/vgamma-db/v1"):

    format            str   format id, bumped on an incompatible change
    axis_names        str[4] "lift_scale", "drag_scale", "alpha_max_rad", "bank_rad"
    axis_<name>       float64 (n_k,) lattice nodes of each axis, increasing
    V, gamma          float64 (N,), (M,) state grid [m/s], [rad]
    forward, backward float32 (n_1, n_2, n_3, n_4, M, N) tube values (negative inside)
    target, trim      float32 same shape: target l(x) and trim-envelope signed distance
    horizon_s         float64 ()
    settings_json     str   solver settings, target kind, numerics fingerprint, build time

Bank enters the V-gamma dynamics only through cos(phi) (and beta sin(phi), beta = 0 here), so the
lattice holds |phi|. Conditions the lattice does not span (stabilizer incidence, thrust limit,
sideslip) raise ValueError naming the field: the caller then solves exactly. The lattice is built at
the parameter file's density; another density is the same lattice with both scales times rho / rho0.

With the identification's posterior covariance sigma (`interpolate(..., sigma=...)`) the database
answers the exact solve's question, the envelope robust to the coefficient ellipsoid (eq. 25): the
robust term is bounded by independent CL and CD changes of kappa standard deviations, i.e. a box of
lift and drag scales (`robust_scale_margins`), and each tube is intersected over the box's corners
and the condition. The stored values need no sigma axis (format unchanged); the query blends five
conditions instead of one. Measured on the product grid with the product identifier's sigma
(tests/rcam/test_value_db_robust.py): no database state lies more than one cell outside the exact
robust sets, and the database keeps 82-96 % of their area (conservative: the box applies the
widest alpha's relative sigma at every state).
"""

from __future__ import annotations

import itertools
import json
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from core.condition import AircraftCondition
from core.envdb.store import sources_fingerprint
from core.hj import SolverSettings
from core.rcam.envelope import DEFAULT_GAMMA, DEFAULT_V, ENVELOPE_SETTINGS, ManeuveringEnvelope, maneuvering_envelope
from core.rcam.parameters import load_rcam
from core.rcam.vgamma import VGammaModel, vgamma_model

FORMAT = "sfe/vgamma-db/v1"
AXES = ("lift_scale", "drag_scale", "alpha_max_rad", "bank_rad")
FIELDS = ("forward", "backward", "target", "trim")

# Default lattice: 9 x 5 x 4 x 6 = 1080 conditions spanning the paper's cases (nominal, icing
# lift 0.8 / drag 1.2, alpha_max 8 deg) and banks up to 50 deg, at the parameter file's density.
# Altitude enters as both scales times rho / rho0 (`ValueDatabase.interpolate`): 0.915 at the
# scenarios' 3000 ft, so the lift axis reaches 0.6 (iced at 3000 ft: 0.73; at 8000 ft: 0.63) and
# drag 0.8 (a nominal aircraft's identified drag scatters around 1, at 3000 ft around 0.92).
# Lift and bank move the envelope most and get the finer spacing; drag moves it little
# (tests/rcam/test_value_db.py checks held-out conditions against exact solves).
DEFAULT_LATTICE = {
    "lift_scale": (0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0),
    "drag_scale": (0.8, 0.9, 1.0, 1.15, 1.3),
    "alpha_max_rad": tuple(np.radians((8.0, 10.25, 12.5, 14.5))),
    "bank_rad": tuple(np.radians((0.0, 10.0, 20.0, 30.0, 40.0, 50.0))),
}


def speed_coordinate(axis: str, x: float) -> float:
    """The coordinate in which the blend weights are linear along each lattice axis.

    The envelope edges are speeds, and a speed set by lift scales as 1/sqrt(lift): V_stall ~
    1/sqrt(lift_scale * CL_max(alpha_max) * cos(phi)) (eq. 30 with the bank of eq. 29). Blending
    linearly in these coordinates tracks the edges between lattice nodes much better than linear in
    the raw condition; drag moves the edges about linearly.
    """
    if axis == "lift_scale":
        return 1.0 / np.sqrt(x)
    if axis == "alpha_max_rad":
        c = load_rcam().c
        return 1.0 / np.sqrt(c[3] + c[4] * x)
    if axis == "bank_rad":
        return 1.0 / np.sqrt(np.cos(x))
    return x


def default_path() -> Path:
    """Where the server keeps its database: env SFE_DB, else ~/.cache/sfe/vgamma_db.npz."""
    return Path(os.environ.get("SFE_DB", Path.home() / ".cache" / "sfe" / "vgamma_db.npz"))


# Everything the stored values depend on: a database built by other numerics or another parameter
# file is stale and is rebuilt, never used (ValueDatabase.stale_reason).
NUMERICS_SOURCES = (
    "rcam/hamiltonian.py",
    "rcam/envelope.py",
    "rcam/vgamma.py",
    "rcam/trim.py",
    "rcam/database.py",
    "data/rcam.toml",
)


def numerics_fingerprint() -> str:
    """Hash of the level-set package (every file under core/hj) and the RCAM numerics above."""
    return sources_fingerprint(NUMERICS_SOURCES)


def robust_scale_margins(model: VGammaModel, sigma, kappa: float = 2.0) -> tuple[float, float]:
    """(eps_L, eps_D): relative lift and drag scale changes that cover the coefficient ellipsoid.

    The robust term of eq. 25, kappa sqrt(w^T Sigma w) with w = G^T q, is at most (triangle
    inequality, splitting w into its drag and lift parts) kappa (|q_V| k V^2 sigma_CD(alpha) +
    |q_gamma| k V cos(phi) sigma_CL(alpha)): an adversary that moves CD and CL each by kappa times
    its own standard deviation at the flown alpha. Relative to the polars that is a lift scale
    change of at most eps_L = max_alpha kappa sigma_CL / |CL| and a drag scale change of eps_D =
    max_alpha kappa sigma_CD / CD over [alpha_min, alpha_max].
    """
    sig = np.asarray(sigma, dtype=float)
    alpha = np.linspace(model.alpha_min, model.alpha_max, 33)
    drag_rows = np.stack([np.ones_like(alpha), alpha, alpha**2], axis=1)
    lift_rows = np.stack([np.ones_like(alpha), alpha], axis=1)
    sd_drag = np.sqrt(np.einsum("ai,ij,aj->a", drag_rows, sig[:3, :3], drag_rows).clip(0.0))
    sd_lift = np.sqrt(np.einsum("ai,ij,aj->a", lift_rows, sig[3:, 3:], lift_rows).clip(0.0))
    cd, cl = drag_rows @ model.c[:3], lift_rows @ model.c[3:]
    return (float(np.max(kappa * sd_lift / np.abs(cl))), float(np.max(kappa * sd_drag / np.abs(cd))))


@dataclass
class ValueDatabase:
    lattice: dict  # axis name -> increasing node tuple
    V: np.ndarray
    gamma: np.ndarray
    values: dict = field(repr=False)  # field name -> (n_1..n_4, M, N) float32
    horizon_s: float = 5.0
    meta: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ build / save / load
    @classmethod
    def build(
        cls,
        lattice: dict | None = None,
        V=None,
        gamma=None,
        horizon_s: float = 5.0,
        target: str = "rectangle",
        settings: SolverSettings | None = None,
        progress: bool = True,
    ) -> ValueDatabase:
        """Solve every lattice condition exactly (tqdm progress bar when `progress`)."""
        lattice = {k: tuple(float(x) for x in v) for k, v in (lattice or DEFAULT_LATTICE).items()}
        if tuple(lattice) != AXES:
            raise ValueError(f"lattice: needs exactly the axes {list(AXES)} in this order, got {list(lattice)}")
        for name, nodes in lattice.items():
            if len(nodes) < 2 or np.any(np.diff(nodes) <= 0):
                raise ValueError(f"lattice.{name}: needs >= 2 increasing nodes, got {nodes}")
        V = DEFAULT_V if V is None else np.asarray(V, dtype=float)
        gamma = DEFAULT_GAMMA if gamma is None else np.asarray(gamma, dtype=float)
        settings = ENVELOPE_SETTINGS if settings is None else settings
        shape = tuple(len(v) for v in lattice.values())
        values = {f: np.empty(shape + (gamma.size, V.size), dtype=np.float32) for f in FIELDS}
        params = load_rcam()
        nodes = list(itertools.product(*(range(n) for n in shape)))
        t0 = time.perf_counter()
        from tqdm import tqdm

        for index in tqdm(nodes, desc="sfe db build", unit="condition", disable=not progress):
            lift, drag, alpha_max, bank = (lattice[a][i] for a, i in zip(AXES, index))
            model = vgamma_model(params, AircraftCondition(lift_scale=lift, drag_scale=drag, alpha_max_rad=alpha_max))
            env = maneuvering_envelope(model, V, gamma, phi=bank, horizon_s=horizon_s, target=target, settings=settings)
            for f, v in zip(FIELDS, (env.forward_value, env.backward_value, env.target_value, env.trim_value)):
                values[f][index] = v
        meta = {
            "settings": asdict(settings),
            "target": target,
            "fingerprint": numerics_fingerprint(),
            "build_s": round(time.perf_counter() - t0, 2),
            "conditions": len(nodes),
        }
        return cls(lattice=lattice, V=V, gamma=gamma, values=values, horizon_s=float(horizon_s), meta=meta)

    def save(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {f"axis_{k}": np.asarray(v) for k, v in self.lattice.items()}
        tmp = path.with_name(path.name + f".{os.getpid()}.tmp.npz")
        np.savez_compressed(
            tmp,
            format=np.array(FORMAT),
            axis_names=np.array(AXES),
            V=self.V,
            gamma=self.gamma,
            horizon_s=np.array(self.horizon_s),
            settings_json=np.array(json.dumps(self.meta)),
            **arrays,
            **self.values,
        )
        os.replace(tmp, path)  # a reader never sees half a file
        return path

    @classmethod
    def load(cls, path) -> ValueDatabase:
        with np.load(Path(path), allow_pickle=False) as z:
            if "format" not in z or str(z["format"]) != FORMAT:
                raise ValueError(f"{path}: not a {FORMAT} database")
            lattice = {str(k): tuple(z[f"axis_{k}"].tolist()) for k in z["axis_names"]}
            return cls(
                lattice=lattice,
                V=z["V"],
                gamma=z["gamma"],
                values={f: z[f] for f in FIELDS},
                horizon_s=float(z["horizon_s"]),
                meta=json.loads(str(z["settings_json"])),
            )

    def stale_reason(self) -> str | None:
        """Why this database must not be used with the code running now (None: it may)."""
        current = numerics_fingerprint()
        if self.meta.get("fingerprint") != current:
            return (
                f"built by other numerics or parameters (fingerprint {self.meta.get('fingerprint')}, current {current})"
            )
        return None

    # ------------------------------------------------------------------ lookup
    def coordinates(self, condition: AircraftCondition, phi: float = 0.0) -> dict:
        """Lattice coordinates of a condition; ValueError for anything the lattice does not span."""
        params = load_rcam()
        if condition.i_h_rad != 0.0:
            raise ValueError(f"condition.i_h_rad: {condition.i_h_rad:g} not covered by the database (only 0)")
        if condition.thrust_max_fraction != 1.0:
            raise ValueError(
                f"condition.thrust_max_fraction: {condition.thrust_max_fraction:g} not covered by the database (only 1)"
            )
        point = {
            "lift_scale": condition.lift_scale,
            "drag_scale": condition.drag_scale,
            "alpha_max_rad": params.alpha_max if condition.alpha_max_rad is None else condition.alpha_max_rad,
            "bank_rad": abs(phi),
        }
        for name, x in point.items():
            lo, hi = self.lattice[name][0], self.lattice[name][-1]
            # 1e-6: at sea level ISA's density and the parameter file's differ in the 8th digit
            if not lo - 1e-6 <= x <= hi + 1e-6:
                raise ValueError(f"{name}: {x:g} outside the database range [{lo:g}, {hi:g}]")
        return point

    def _weights(self, point: dict):
        """Per axis: (lower node index, weight of the upper node), linear in `speed_coordinate`."""
        out = []
        for name in AXES:
            nodes = np.asarray(self.lattice[name])
            i = int(np.clip(np.searchsorted(nodes, point[name], side="right") - 1, 0, nodes.size - 2))
            s0, s1, s = (speed_coordinate(name, x) for x in (nodes[i], nodes[i + 1], point[name]))
            out.append((i, float(np.clip((s - s0) / (s1 - s0), 0.0, 1.0))))
        return out

    def interpolate_values(self, condition: AircraftCondition, phi: float = 0.0, fields=FIELDS) -> dict:
        """Multilinear blend of the stored value `fields` at a condition."""
        weights = self._weights(self.coordinates(condition, phi))
        out = {f: np.zeros(self.values[f].shape[-2:], dtype=np.float32) for f in fields}
        for corner in itertools.product((0, 1), repeat=len(AXES)):
            w = np.prod([wk if c else 1.0 - wk for (_, wk), c in zip(weights, corner)])
            if w == 0.0:
                continue
            index = tuple(i + c for (i, _), c in zip(weights, corner))
            for f in fields:
                out[f] += np.float32(w) * self.values[f][index]
        return out

    def clamped(self, condition: AircraftCondition) -> AircraftCondition:
        """A robust corner's lift and drag scales moved onto the lattice's edge if they lie within one
        edge cell beyond it (a nominal aircraft's lift box reaches past 1.0); ValueError further out:
        a posterior that wide is not covered, the caller solves exactly."""
        moved = {}
        for name in ("lift_scale", "drag_scale"):
            nodes, x = self.lattice[name], getattr(condition, name)
            if not 2 * nodes[0] - nodes[1] <= x <= 2 * nodes[-1] - nodes[-2]:
                raise ValueError(
                    f"{name}: the robust box of sigma reaches {x:g}, beyond one cell outside the "
                    f"database range [{nodes[0]:g}, {nodes[-1]:g}]"
                )
            moved[name] = float(np.clip(x, nodes[0], nodes[-1]))
        return replace(condition, **moved)

    def robust_values(self, condition: AircraftCondition, phi: float = 0.0, margins=(0.0, 0.0)) -> dict:
        """Blended values at the condition, its tubes intersected over the scale box of `margins`.

        Each tube's value is the largest over the condition and the four corners (lift_scale (1 +/-
        eps_L), drag_scale (1 +/- eps_D)): a state is inside only if it is inside for every corner.
        Corners beyond the lattice: see `clamped`. Target and trim are the condition's own.
        """
        v = self.interpolate_values(condition, phi)
        eps_lift, eps_drag = margins
        if eps_lift == 0.0 and eps_drag == 0.0:
            return v
        for sl, sd in itertools.product((-1.0, 1.0), repeat=2):
            corner = self.clamped(
                replace(
                    condition,
                    lift_scale=condition.lift_scale * (1.0 + sl * eps_lift),
                    drag_scale=condition.drag_scale * (1.0 + sd * eps_drag),
                )
            )
            w = self.interpolate_values(corner, phi, fields=("forward", "backward"))
            for f in ("forward", "backward"):
                np.maximum(v[f], w[f], out=v[f])
        return v

    def interpolate(
        self, condition: AircraftCondition, phi: float = 0.0, sigma=None, kappa: float = 2.0, rho: float | None = None
    ) -> ManeuveringEnvelope:
        """The envelope at a condition and air density `rho` (None: the parameter file's, which the
        lattice is built at); with the posterior covariance `sigma` of the identified coefficients
        (core/rcam/hamiltonian.py, eq. 25) the same kind of envelope as the exact robust solve: the
        tubes intersected over the lift/drag scale box that `robust_scale_margins` draws around the
        condition.

        Density enters the reduced model (eq. 9) only through k = rho S / (2 m), which multiplies CL
        and CD alike, so flying at rho is flying at the lattice's density with both scales times
        rho / rho0 (the masks agree cell for cell, tests/rcam/test_value_db_robust.py)."""
        t0 = time.perf_counter()
        # relative to the identified polars, before the density scaling (sigma is of those)
        margins = (
            (0.0, 0.0) if sigma is None else robust_scale_margins(vgamma_model(load_rcam(), condition), sigma, kappa)
        )
        if rho is not None:
            r = rho / load_rcam().rho0
            condition = replace(condition, lift_scale=condition.lift_scale * r, drag_scale=condition.drag_scale * r)
        v = self.robust_values(condition, phi, margins)
        forward, backward = v["forward"] <= 0, v["backward"] <= 0
        return ManeuveringEnvelope(
            V=self.V,
            gamma=self.gamma,
            target=v["target"] <= 0,
            trim=v["trim"] <= 0,
            forward=forward,
            backward=backward,
            safe=forward & backward,
            forward_value=v["forward"],
            backward_value=v["backward"],
            horizon_s=self.horizon_s,
            solve_s=time.perf_counter() - t0,
            source="database",
            target_value=v["target"],
            trim_value=v["trim"],
        )

    def info(self) -> dict:
        return {
            "format": FORMAT,
            "lattice": {k: list(v) for k, v in self.lattice.items()},
            "conditions": int(np.prod([len(v) for v in self.lattice.values()])),
            "grid": {
                "V_mps": [float(self.V[0]), float(self.V[-1]), int(self.V.size)],
                "gamma_rad": [float(self.gamma[0]), float(self.gamma[-1]), int(self.gamma.size)],
            },
            "horizon_s": self.horizon_s,
            **self.meta,
        }


def load_or_build(path=None, progress: bool = False) -> ValueDatabase:
    """The database at `path` (default `default_path()`), built and saved first if missing or stale."""
    path = default_path() if path is None else Path(path)
    if path.exists():
        db = ValueDatabase.load(path)
        if db.stale_reason() is None:
            return db
    db = ValueDatabase.build(progress=progress)
    db.save(path)
    return db
