"""The truth simulator: 6-DOF RCAM + autopilot + Dryden turbulence + sensors, driven by a scenario.

Scenario events act as their `at_s` passes: airframe events (aero_scale, alpha_max, stabilizer,
thrust_limit) through core.scenario.ConditionTrack on the truth's AircraftCondition, `pilot` on the
autopilot's commands, `turbulence` on the gust filters, `sensor` on the sensor suite.
Fixed-step RK4 at `rate_hz` (>= 100 Hz); the sensors sample every rate_hz / sensor_rate_hz steps.

Terrain is flat at the scenario's `terrain_elevation_m`. The step that takes the aircraft down to it
is a ground contact, which ends the flight: `ground_contact_t_s` records its time, the state stays
where it touched (no ground dynamics are modelled, so nothing flies on underground) and later steps
advance only the clock, so that a caller pacing the simulator to wall time does not fall behind.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from core.atmosphere import density_fast
from core.condition import AircraftCondition
from core.rcam.truth.autopilot import Autopilot, AutopilotModes, ControlLimits, Excitation, FlightState, PilotCommands
from core.rcam.truth.rcam6dof import COMPILED, TruthKernels, environment, load_rcam6dof, trim, trimmed_lift
from core.scenario import RECENT_EVENTS, ConditionTrack, Scenario
from core.sensors import SensorSample, SensorSuite
from core.turbulence import DrydenTurbulence


@dataclass(frozen=True)
class TruthState:
    t_s: float
    tas_mps: float
    alpha_rad: float
    beta_rad: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    gamma_rad: float
    altitude_m: float
    p_radps: float
    q_radps: float
    r_radps: float
    thrust_N: float
    elevator_rad: float
    i_h_rad: float
    vs_mps: float
    aileron_rad: float
    rudder_rad: float
    rho_kgpm3: float
    CL: float  # truth's aerodynamic coefficients now (oracle)
    CD: float
    ground_contact: bool  # the flight has ended on the terrain (Simulator.ground_contact_t_s)
    modes: AutopilotModes  # the autopilot's modes and selected altitude (flight-mode annunciator)


@dataclass(frozen=True)
class Recording:
    sensors: np.ndarray  # (n, len(SAMPLE_FIELDS)) measured, NaN where dropped out
    truth: np.ndarray  # (n, len(SAMPLE_FIELDS)) the same samples without noise, bias or dropout
    CL: np.ndarray  # truth's aerodynamic coefficients at the samples
    CD: np.ndarray


# lift and drag scale spacing of OracleLift's nodes: the truth's trimmed polar departs from the
# clean one scaled smoothly (icing's 0.8 / 1.2 trims to CL0 1.65 % and CLa 0.65 % above 0.8 times
# the clean polar: the thrust of the higher drag and the tail's share move the trim), so a bilinear
# blend over cells of 0.1 matches a sweep at the condition itself to 0.01 % (tests/core/test_trim_lift.py)
ORACLE_LIFT_STEP = 0.1
# the (lift, drag) scales OracleLift trims at, the value database's lattice (core.rcam.database):
# 5 x 6 nodes of 70-100 ms each at most
ORACLE_LIFT_SPAN = ((0.6, 1.0), (0.8, 1.3))


@dataclass(frozen=True)
class OracleLift:
    """The oracle's lift: (CL0, CLa) of the 6-DOF's lift along its own trims (rcam6dof.trimmed_lift)
    at the truth's lift and drag scales, at an altitude: the polar the identification estimates
    (Table 1's holds the tail at zero elevator). Sweeps at the nodes of an ORACLE_LIFT_STEP lattice
    of both scales (70-100 ms each, cached), blended bilinearly between them."""

    altitude_m: float
    kernels: TruthKernels = COMPILED

    def polar(self, condition: AircraftCondition) -> np.ndarray:
        """Outside ORACLE_LIFT_SPAN the clean aircraft's polar scaled by the lift scale: a sweep there
        can take seconds or fail to trim (an injected lift scale of 0.5 took 2.3 s), and the frame
        thread that asks must not stall."""
        (l_lo, l_hi), (d_lo, d_hi) = ORACLE_LIFT_SPAN
        if not (l_lo <= condition.lift_scale <= l_hi and d_lo <= condition.drag_scale <= d_hi):
            return condition.lift_scale * self.node(round(1.0 / ORACLE_LIFT_STEP), round(1.0 / ORACLE_LIFT_STEP))
        x = np.array([condition.lift_scale, condition.drag_scale]) / ORACLE_LIFT_STEP
        lo = np.floor(x + 1e-9)
        w = x - lo
        out = np.zeros(2)
        for i in (0, 1):
            for j in (0, 1):
                weight = (w[0] if i else 1.0 - w[0]) * (w[1] if j else 1.0 - w[1])
                if weight > 0.0:
                    out += weight * self.node(int(lo[0]) + i, int(lo[1]) + j)
        return out

    def node(self, i: int, j: int) -> np.ndarray:
        """The sweep's polar at lift scale i and drag scale j ORACLE_LIFT_STEPs."""
        h = self.altitude_m
        cond = AircraftCondition(lift_scale=round(i * ORACLE_LIFT_STEP, 6), drag_scale=round(j * ORACLE_LIFT_STEP, 6))
        return trimmed_lift(h, float(density_fast(h)), cond, self.kernels).polar


def scenario_trimmed_lift(scenario: Scenario, kernels: TruthKernels = COMPILED) -> OracleLift:
    """The oracle's lift (OracleLift) at the scenario's initial altitude."""
    return OracleLift(scenario.initial.altitude_m, kernels)


class Simulator:
    def __init__(
        self,
        scenario: Scenario,
        seed: int = 0,
        rate_hz: float = 100.0,
        excitation: bool = True,
        sensor_rate_hz: float | None = None,
        kernels: TruthKernels = COMPILED,
    ):
        """rate_hz: the fixed RK4 step rate (>= 100 Hz); sensor_rate_hz: the sample rate (default
        rate_hz), rate_hz / sensor_rate_hz must be a whole number; kernels: the dynamics compiled
        (default) or interpreted (rcam6dof.interpreted_kernels: nothing to compile, for real time)."""
        if scenario.aircraft != "rcam":
            raise ValueError(f"scenario {scenario.name!r}: the truth simulator flies 'rcam', not {scenario.aircraft!r}")
        if not 100.0 <= rate_hz <= 2000.0:
            raise ValueError(f"rate_hz = {rate_hz:g} is outside the allowed range [100, 2000] Hz")
        sensor_rate_hz = rate_hz if sensor_rate_hz is None else sensor_rate_hz
        ratio = rate_hz / sensor_rate_hz
        if not (20.0 <= sensor_rate_hz <= rate_hz and abs(ratio - round(ratio)) < 1e-9):
            raise ValueError(
                f"sensor_rate_hz = {sensor_rate_hz:g} must lie in [20, rate_hz] Hz and divide rate_hz = {rate_hz:g} Hz"
            )
        self.steps_per_sample = int(round(ratio))
        self._steps = 0
        self.scenario = scenario
        self.terrain_m = scenario.terrain_elevation_m
        # None: the autopilot reads the truth; else a map of the truth's FlightState to what it reads
        # (the server's identified mode: the sensed state, core.estimator.air_data.AirData.autopilot_state)
        self.autopilot_input: Callable[[FlightState], FlightState] | None = None
        self.ground_contact_t_s: float | None = None
        self.data = load_rcam6dof()
        self.kernels = kernels
        self.params = self.data.params
        self.dt = 1.0 / rate_hz
        self.t_s = 0.0
        # the newest events and how many there were: memory and frames stay bounded however many act
        self.events_applied: deque = deque(maxlen=RECENT_EVENTS)
        self.events_count = 0
        self._track = ConditionTrack()
        self._inputs_of: AircraftCondition | None = None
        self._pending = scenario.sorted_events()
        sensor_rng, gust_rng = np.random.default_rng(seed).spawn(2)
        raw = self.data.raw
        self.sensor_suite = SensorSuite(raw["sensors"], sensor_rng)
        self.turbulence = DrydenTurbulence(vertical_scale_ratio=raw["turbulence"]["vertical_scale_ratio"], rng=gust_rng)
        self._gust = np.zeros(3)
        ini = scenario.initial
        # a level start holds its altitude (ALT), a climbing or descending one its flight path (FPA)
        self.pilot = PilotCommands(
            tas_mps=ini.tas_mps,
            gamma_rad=math.radians(ini.gamma_deg),
            phi_rad=math.radians(ini.phi_deg),
            excitation=excitation,
            altitude_m=ini.altitude_m if ini.gamma_deg == 0.0 else None,
        )
        self._apply_due_events()  # events at t = 0 act on the trimmed start
        tp = trim(
            self.data,
            ini.tas_mps,
            self.pilot.gamma_rad,
            ini.altitude_m,
            self._rho(ini.altitude_m),
            self.condition(),
            self.pilot.phi_rad,
            kernels,
        )
        self.x = tp.state.copy()
        self.controls = tp.controls.copy()
        self.autopilot = Autopilot(self.params, raw["autopilot"], Excitation.from_config(raw["excitation"]))
        self.autopilot.initialise(self._flight_state(self._env()), self.pilot, tp.controls)
        self._sample = self._measure(self._env())

    # -- events -------------------------------------------------------------------------------
    def _apply_due_events(self) -> None:
        while self._pending and self._pending[0].at_s <= self.t_s + 1e-9:
            self._apply(self._pending.pop(0))

    def _apply(self, ev) -> None:
        match ev.kind:
            case "pilot":
                self.pilot.apply_event(ev)
            case "turbulence":
                self.turbulence.set(ev.intensity_mps, ev.scale_length_m)
            case "sensor":
                self.sensor_suite.apply_event(ev, self.t_s)
        self._track.apply(ev, ev.at_s)
        self.events_applied.append(ev)
        self.events_count += 1

    def apply_event(self, event) -> None:
        """Apply a validated event now (its at_s is replaced by the current time, so ramps start now)."""
        self._apply(event.model_copy(update={"at_s": self.t_s}))

    def condition(self) -> AircraftCondition:
        """The truth's airframe condition now (oracle mode); the same object while no ramp runs."""
        return self._track.at(self.t_s)

    # -- dynamics -----------------------------------------------------------------------------
    def _rho(self, h: float) -> float:
        return float(density_fast(h))

    def _env(self) -> np.ndarray:
        return environment(self.data, self.condition(), self._rho(self.x[11]), self._gust)

    def _limits(self, cond: AircraftCondition) -> ControlLimits:
        p = self.params
        return ControlLimits(
            aileron=self.data.aileron_limits,
            elevator=(p.elevator_min, p.elevator_max),
            rudder=self.data.rudder_limits,
            thrust_min=p.T_min,
            thrust_max=p.T_max * cond.thrust_max_fraction,
            alpha_max=p.alpha_max if cond.alpha_max_rad is None else cond.alpha_max_rad,
        )

    def _step_inputs(self, cond: AircraftCondition) -> tuple[np.ndarray, ControlLimits]:
        """(environment vector without density and gust, control limits) of a condition, rebuilt only
        when the condition object changes (it is kept while no ramp runs, see `condition`)."""
        if self._inputs_of is not cond:
            self._inputs_of = cond
            self._inputs = environment(self.data, cond, 0.0), self._limits(cond)
        return self._inputs

    def _flight_state(self, env: np.ndarray) -> FlightState:
        Va, alpha, beta = self.kernels.air_data(self.x, env)
        _, _, _, p, q, r, phi, theta, *_ = self.x.tolist()  # Python floats: the loops' arithmetic is scalar
        return FlightState(
            tas_mps=Va,
            alpha_rad=alpha,
            beta_rad=beta,
            phi_rad=phi,
            theta_rad=theta,
            gamma_rad=self.kernels.flight_path_angle(self.x),
            p_radps=p,
            q_radps=q,
            r_radps=r,
            rho=float(env[4]),
            altitude_m=self.x[11].item(),
        )

    def _autopilot_controls(self, state: FlightState, limits: ControlLimits) -> np.ndarray:
        """This step's controls: the autopilot flies on what `autopilot_input` gives it (in the
        server's identified mode the sensed state, core/estimator/air_data.py), else on the truth."""
        if self.autopilot_input is not None:
            state = self.autopilot_input(state)
        return self.autopilot.control(self.t_s, self.dt, state, self.pilot, limits)

    def step(self, n: int = 1) -> None:
        """Advance n fixed RK4 steps; events whose at_s has passed are applied first."""
        d = self.data
        for _ in range(int(n)):
            if self.ground_contact_t_s is not None:
                self.t_s += self.dt
                continue
            self._apply_due_events()
            env_base, limits = self._step_inputs(self.condition())
            u, v, w, *_, h = self.x.tolist()
            self._gust = self.turbulence.step(self.dt, math.sqrt(u * u + v * v + w * w))
            env = env_base.copy()
            env[4], env[5:8] = self._rho(h), self._gust
            self.controls = self._autopilot_controls(self._flight_state(env), limits)
            self.x = self.kernels.rk4_step(self.x, self.controls, env, d.packed, d.inertia_inv, d.inertia, self.dt)
            self.t_s += self.dt
            self._steps += 1
            if self._steps % self.steps_per_sample == 0:
                self._sample = self._measure(env)
            if self.x[11] <= self.terrain_m:
                self.ground_contact_t_s = self.t_s

    @property
    def ground_contact(self) -> bool:
        return self.ground_contact_t_s is not None

    def run_until(self, t_end_s: float) -> None:
        self.step(max(0, int(round((t_end_s - self.t_s) / self.dt))))

    # -- outputs ------------------------------------------------------------------------------
    def _truth_vector(self, env: np.ndarray) -> np.ndarray:
        """Truth values in SAMPLE_FIELDS order (specific force from the current forces)."""
        Fx, Fy, Fz, _, _, _, Va, alpha, beta = self.kernels.forces_moments(self.x, self.controls, env, self.data.packed)
        m = self.params.mass
        x, u = self.x.tolist(), self.controls.tolist()
        return np.array(
            [
                self.t_s,
                Va,
                alpha,
                beta,
                Fx / m,
                Fy / m,
                Fz / m,
                x[3],
                x[4],
                x[5],
                x[6],
                x[7],
                x[8],
                self.kernels.flight_path_angle(self.x),
                x[11],
                u[3],
                u[1],
                float(env[0]),
            ]
        )

    def _measure(self, env: np.ndarray) -> np.ndarray:
        self._truth_row = self._truth_vector(env)
        return self.sensor_suite.measure(self._truth_row)

    def record(self, duration_s: float) -> Recording:
        """Fly on for duration_s and return every sensor sample with the truth behind it, up to a
        ground contact (the recording then ends with the sample taken at the contact)."""
        n = int(round(duration_s / (self.dt * self.steps_per_sample)))
        width = len(self._sample)
        sensors, truth, coeffs = np.empty((n, width)), np.empty((n, width)), np.empty((n, 2))
        k = 0
        while k < n and not self.ground_contact:
            self.step(self.steps_per_sample)
            sensors[k], truth[k] = self._sample, self._truth_row
            t = self.truth()
            coeffs[k] = t.CL, t.CD
            k += 1
        return Recording(sensors=sensors[:k], truth=truth[:k], CL=coeffs[:k, 0], CD=coeffs[:k, 1])

    def sensors(self) -> SensorSample | None:
        """The latest sensor sample, or None while any channel is dropped out."""
        if np.isnan(self._sample).any():
            return None
        return SensorSample.from_array(self._sample)

    def sensor_row(self) -> np.ndarray:
        """The latest sample as an array in SAMPLE_FIELDS order, NaN in dropped-out channels (for logs)."""
        return self._sample.copy()

    def truth(self) -> TruthState:
        env = self._env()
        x, u = self.x, self.controls
        Va, alpha, beta = self.kernels.air_data(x, env)
        CL, CD, *_ = self.kernels.aero_coefficients(
            self.data.packed, alpha, beta, Va, x[3], x[4], x[5], u[0], u[1], u[2], env[0], env[1], env[2], env[3]
        )
        return TruthState(
            t_s=self.t_s,
            tas_mps=Va,
            alpha_rad=alpha,
            beta_rad=beta,
            phi_rad=x[6],
            theta_rad=x[7],
            psi_rad=x[8],
            gamma_rad=self.kernels.flight_path_angle(x),
            altitude_m=x[11],
            p_radps=x[3],
            q_radps=x[4],
            r_radps=x[5],
            thrust_N=u[3],
            elevator_rad=u[1],
            i_h_rad=env[0],
            vs_mps=self.kernels.derivative_h(x),
            aileron_rad=u[0],
            rudder_rad=u[2],
            rho_kgpm3=env[4],
            CL=CL,
            CD=CD,
            ground_contact=self.ground_contact,
            modes=self.autopilot.modes(self.pilot),
        )

    def trimmed_lift(self) -> OracleLift:
        """The oracle's lift (scenario_trimmed_lift)."""
        return scenario_trimmed_lift(self.scenario, self.kernels)
