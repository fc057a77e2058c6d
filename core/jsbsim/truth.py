"""A JSBSim aircraft as the truth simulator (issue 18): the interface of
core.rcam.truth.simulator.Simulator (step, sensors, sensor_row, truth, condition, apply_event,
events_applied/count, ground contact), so that `sfe simulate`, `sfe serve` and the tests fly it in
place of the RCAM (`--truth jsbsim:NAME`; `truth_simulator` picks one).

What flies:
* the model: JSBSim's own flight dynamics, engines and flight-control system, clean configuration,
  fuel frozen (the mass stays the aircraft file's), from JSBSim's trim at the scenario's initial state
  (core.jsbsim.trim; wings level);
* the autopilot: core.rcam.truth.autopilot.Autopilot, whose loops are aircraft-independent (their
  feed-forward is eq. 9 trimmed with the aircraft file's priors, the integrators carry the rest),
  with the gains and the multisine excitation of rcam_6dof.toml, the alpha multisine at half its
  amplitude (ALPHA_EXCITATION_SCALE). Its surface commands go to JSBSim's
  normalised inputs (elevator over the file's elevator travel; aileron with JSBSim's sign, positive
  rolling right); the rudder is left to the model's own yaw damper. Its thrust command is tracked by
  a throttle integrator (JSBSim's engines have spool-up dynamics: the flown thrust lags it and is
  what the sensors log); while the throttle sits at a stop, the autopilot's thrust limit is the
  thrust flown there, so that its speed integrator does not wind up;
* the scenario: `aero_scale` scales JSBSim's lift and drag functions (core.jsbsim.definition),
  `thrust_limit` caps the throttle at sqrt(fraction) (a turbine's thrust grows with the square of
  its normalised spool speed, which follows the throttle: JSBSim's FGTurbine) and the autopilot's
  thrust command at the fraction of the file's maximum, `alpha_max` sets the autopilot's alpha
  protection (the stall warning; JSBSim's lift curve is the model's own), `pilot`, `sensor`
  (core.sensors) and `turbulence` (core.turbulence's Dryden gusts, rotated to JSBSim's north-east-down
  gust inputs) as on the RCAM. `stabilizer` events have no counterpart (the JSBSim aircraft have no
  separate stabilizer) and are refused; `alpha_min` bounds the envelope only, as on the RCAM.
"""

from __future__ import annotations

import math
import tomllib
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from core.condition import AircraftCondition
from core.jsbsim.definition import DRAG_SCALE, LIFT_SCALE, new_fdm
from core.jsbsim.forces import FT, aero_coefficients, engine_count, sample_row
from core.jsbsim.spec import CITATION, truth_model
from core.jsbsim.trim import trim
from core.rcam.parameters import DATA_DIR, RcamParameters, load_aircraft
from core.rcam.truth.autopilot import Autopilot, ControlLimits, Excitation, FlightState, PilotCommands
from core.rcam.truth.simulator import Simulator, TruthState
from core.scenario import RECENT_EVENTS, ConditionTrack, Scenario
from core.sensors import SAMPLE_FIELDS, SensorSuite
from core.turbulence import DrydenTurbulence

UNSUPPORTED_EVENTS = {"stabilizer": "the JSBSim aircraft have no separate stabilizer"}
THROTTLE_GAIN = 1.0  # throttle per second per unit of (thrust error / maximum thrust): ~1 s loop
AILERON_TRAVEL_RAD = 0.35  # the autopilot's aileron range (the 737's aileron travel)
# The 737's polar is not eq. 6-7 (elevator lift, a tabulated CD0): at the RCAM's 0.8 deg per
# component the slow alpha multisine moves that misfit enough for the change detector (its threshold
# is the RCAM's) to flag a change every 4 s of a nominal flight (7 in 60 s); at 0.4 deg it flags none
# there and still finds the icing ramp (tests/jsbsim/test_truth.py).
ALPHA_EXCITATION_SCALE = 0.5
RHO_SLUG_FT3 = 515.3788  # kg/m^3 per slug/ft^3
_IX = {f: i for i, f in enumerate(SAMPLE_FIELDS)}


def truth_simulator(spec: str, scenario: Scenario, aircraft: str | None = None, rcam_kernels=None, **kwargs):
    """The truth simulator of a `--truth` spec with the simulator keywords (seed, rate_hz,
    excitation, sensor_rate_hz); `aircraft`: the aircraft file of a JSBSim truth (default its name);
    `rcam_kernels`: the RCAM truth's dynamics, compiled or interpreted (None: compiled)."""
    model = truth_model(spec)
    if spec == CITATION:
        raise ValueError(
            "--truth citation: the damaged Citation II flies in `sfe serve --aircraft citation` only "
            "(its simulator writes no sensor log)"
        )
    if model is None:
        from core.rcam.truth.simulator import COMPILED, Simulator

        if aircraft not in (None, "rcam"):
            raise ValueError(f"--aircraft {aircraft!r}: the RCAM truth flies the 'rcam' aircraft file")
        return Simulator(scenario, kernels=COMPILED if rcam_kernels is None else rcam_kernels, **kwargs)
    return JSBSimTruth(scenario, model, load_aircraft(aircraft or model), **kwargs)


def gust_ned(gust_body: np.ndarray, phi: float, theta: float, psi: float) -> np.ndarray:
    """A body-axis vector in north-east-down axes (the transpose of the 3-2-1 rotation)."""
    cf, sf, ct, st, cp, sp = (
        math.cos(phi),
        math.sin(phi),
        math.cos(theta),
        math.sin(theta),
        math.cos(psi),
        math.sin(psi),
    )
    R = np.array(
        [
            [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
            [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
            [-st, sf * ct, cf * ct],
        ]
    )
    return R @ gust_body


@dataclass
class _Throttle:
    """The throttle integrator that tracks the autopilot's thrust command (module docstring)."""

    position: float
    cap: float = 1.0

    def follow(self, command_N: float, flown_N: float, thrust_max_N: float, dt: float) -> float:
        self.position += THROTTLE_GAIN * (command_N - flown_N) / thrust_max_N * dt
        self.position = min(max(self.position, 0.0), self.cap)
        return self.position

    @property
    def at_stop(self) -> tuple[bool, bool]:
        return self.position <= 0.0, self.position >= self.cap


class JSBSimTruth:
    """A JSBSim aircraft flown through a scenario (module docstring)."""

    def __init__(
        self,
        scenario: Scenario,
        model: str,
        params: RcamParameters,
        seed: int = 0,
        rate_hz: float = 100.0,
        excitation: bool = True,
        sensor_rate_hz: float | None = None,
    ):
        if not 50.0 <= rate_hz <= 1000.0:
            raise ValueError(f"rate_hz = {rate_hz:g} is outside the allowed range [50, 1000] Hz")
        sensor_rate_hz = rate_hz if sensor_rate_hz is None else sensor_rate_hz
        ratio = rate_hz / sensor_rate_hz
        if not (20.0 <= sensor_rate_hz <= rate_hz and abs(ratio - round(ratio)) < 1e-9):
            raise ValueError(f"sensor_rate_hz = {sensor_rate_hz:g} must lie in [20, rate_hz] and divide rate_hz")
        for ev in scenario.events:
            self._check_supported(ev)
        self.model, self.params, self.scenario = model, params, scenario
        self.steps_per_sample = int(round(ratio))
        self.dt = 1.0 / rate_hz
        self.t_s = 0.0
        self._steps = 0
        self.terrain_m = scenario.terrain_elevation_m
        self.ground_contact_t_s: float | None = None
        self.events_applied: deque = deque(maxlen=RECENT_EVENTS)
        self.events_count = 0
        self._track = ConditionTrack()
        self._pending = scenario.sorted_events()
        raw = tomllib.loads((DATA_DIR / "rcam_6dof.toml").read_text())
        sensor_rng, gust_rng = np.random.default_rng(seed).spawn(2)
        self.sensor_suite = SensorSuite(raw["sensors"], sensor_rng)
        self.turbulence = DrydenTurbulence(vertical_scale_ratio=raw["turbulence"]["vertical_scale_ratio"], rng=gust_rng)
        ini = scenario.initial
        self.pilot = PilotCommands(
            tas_mps=ini.tas_mps,
            gamma_rad=math.radians(ini.gamma_deg),
            phi_rad=math.radians(ini.phi_deg),
            excitation=excitation,
            altitude_m=ini.altitude_m if ini.gamma_deg == 0.0 else None,
        )
        self._apply_due_events()
        self.fdm = new_fdm(model, self.dt)
        self.engines = engine_count(self.fdm)
        self.fdm["ic/terrain-elevation-ft"] = self.terrain_m / FT
        self._scales = (1.0, 1.0)
        self._set_scales(self.condition())
        tp = trim(self.fdm, ini.tas_mps, self.pilot.gamma_rad, ini.altitude_m)
        if not tp.found:
            raise ValueError(
                f"scenario {scenario.name!r}: JSBSim's {model} has no trim at {ini.tas_mps:g} m/s, "
                f"gamma {ini.gamma_deg:g} deg, {ini.altitude_m:g} m"
            )
        self.fdm["propulsion/fuel_freeze"] = 1
        self.fdm["fcs/pitch-trim-cmd-norm"] = 0.0  # the elevator command carries the trim from here
        self._throttle = _Throttle(tp.throttle)
        self._row = sample_row(self.fdm, self.engines)
        self._row[_IX["elevator_rad"]] = tp.elevator_rad
        self.controls = np.array([0.0, tp.elevator_rad, 0.0, tp.thrust_N])
        exc = dict(raw["excitation"])
        exc["alpha_amplitude_deg"] *= ALPHA_EXCITATION_SCALE
        self.autopilot = Autopilot(params, raw["autopilot"], Excitation.from_config(exc))
        self.autopilot.initialise(self._flight_state(), self.pilot, self.controls)
        self.autopilot_input: Callable[[FlightState], FlightState] | None = None  # as Simulator's
        self._sample = self.sensor_suite.measure(self._row)

    # -- events
    @staticmethod
    def _check_supported(ev) -> None:
        if ev.kind in UNSUPPORTED_EVENTS:
            raise ValueError(f"{ev.kind!r} events are not modelled on the JSBSim truth: {UNSUPPORTED_EVENTS[ev.kind]}")

    # The scenario-event logic is the RCAM simulator's, over the same attributes (_pending, _track,
    # pilot, turbulence, sensor_suite, events_applied/count): one implementation for both truths.
    _apply_due_events = Simulator._apply_due_events
    _apply = Simulator._apply
    _autopilot_controls = Simulator._autopilot_controls

    def apply_event(self, event) -> None:
        """Apply a validated event now (ValueError for a kind the JSBSim truth does not model)."""
        self._check_supported(event)
        Simulator.apply_event(self, event)

    def condition(self) -> AircraftCondition:
        return self._track.at(self.t_s)

    def trimmed_lift(self) -> None:
        """No trimmed polar of its own: the oracle keeps the aircraft file's (JSBSim's aerodynamics
        are tables, not eq. 6-7; the RCAM truth's counterpart is rcam6dof.trimmed_lift)."""
        return None

    def _set_scales(self, cond: AircraftCondition) -> None:
        scales = (cond.lift_scale, cond.drag_scale)
        if scales != self._scales:
            self.fdm[LIFT_SCALE], self.fdm[DRAG_SCALE] = scales
            self._scales = scales

    # -- dynamics
    def _flight_state(self) -> FlightState:
        r = self._row.tolist()
        return FlightState(
            tas_mps=r[_IX["tas_mps"]],
            alpha_rad=r[_IX["alpha_rad"]],
            beta_rad=r[_IX["beta_rad"]],
            phi_rad=r[_IX["phi_rad"]],
            theta_rad=r[_IX["theta_rad"]],
            gamma_rad=r[_IX["gamma_rad"]],
            p_radps=r[_IX["p_radps"]],
            q_radps=r[_IX["q_radps"]],
            r_radps=r[_IX["r_radps"]],
            rho=self.fdm["atmosphere/rho-slugs_ft3"] * RHO_SLUG_FT3,
            altitude_m=r[_IX["altitude_m"]],
        )

    def _limits(self, cond: AircraftCondition, flown_N: float) -> ControlLimits:
        p = self.params
        self._throttle.cap = math.sqrt(cond.thrust_max_fraction)
        at_idle, at_cap = self._throttle.at_stop
        thrust_max = p.T_max * cond.thrust_max_fraction
        return ControlLimits(
            aileron=(-AILERON_TRAVEL_RAD, AILERON_TRAVEL_RAD),
            elevator=(p.elevator_min, p.elevator_max),
            rudder=(0.0, 0.0),
            thrust_min=flown_N if at_idle else p.T_min,
            thrust_max=min(flown_N, thrust_max) if at_cap else thrust_max,
            alpha_max=p.alpha_max if cond.alpha_max_rad is None else cond.alpha_max_rad,
        )

    def step(self, n: int = 1) -> None:
        """Advance n steps of dt; events whose at_s has passed are applied first."""
        fdm = self.fdm
        for _ in range(int(n)):
            if self.ground_contact_t_s is not None:
                self.t_s += self.dt
                continue
            self._apply_due_events()
            cond = self.condition()
            self._set_scales(cond)
            s = self._flight_state()
            if self.turbulence.intensity_mps > 0.0:
                g = gust_ned(
                    self.turbulence.step(self.dt, s.tas_mps), s.phi_rad, s.theta_rad, self._row[_IX["psi_rad"]]
                )
                for key, value in zip(("north", "east", "down"), g / FT, strict=True):
                    fdm[f"atmosphere/gust-{key}-fps"] = value
            flown = self._row[_IX["thrust_N"]]
            self.controls = self._autopilot_controls(s, self._limits(cond, flown))
            aileron, elevator, _, thrust = self.controls.tolist()
            fdm["fcs/elevator-cmd-norm"] = elevator / self.params.elevator_max
            fdm["fcs/aileron-cmd-norm"] = -aileron / AILERON_TRAVEL_RAD  # JSBSim: positive rolls right
            throttle = self._throttle.follow(thrust, flown, self.params.T_max, self.dt)
            for e in range(self.engines):
                fdm[f"fcs/throttle-cmd-norm[{e}]"] = throttle
            fdm.run()
            self.t_s += self.dt
            self._steps += 1
            self._row = sample_row(fdm, self.engines)
            self._row[_IX["t_s"]] = self.t_s
            if self._steps % self.steps_per_sample == 0:
                self._sample = self.sensor_suite.measure(self._row)
            if self._row[_IX["altitude_m"]] <= self.terrain_m:
                self.ground_contact_t_s = self.t_s

    ground_contact = Simulator.ground_contact
    run_until = Simulator.run_until

    # -- outputs
    sensors = Simulator.sensors  # the latest sample (None while a channel is dropped out)
    sensor_row = Simulator.sensor_row  # the latest sample, NaN in dropped-out channels

    def truth_row(self) -> np.ndarray:
        """The truth's values now in SAMPLE_FIELDS order (no noise, bias or dropout)."""
        return self._row.copy()

    def aero_coefficients(self) -> tuple[float, float]:
        """(CL, CD) of JSBSim's own aerodynamic forces now."""
        return aero_coefficients(self.fdm)

    def truth(self) -> TruthState:
        r, fdm = self._row.tolist(), self.fdm
        CL, CD = aero_coefficients(fdm)
        return TruthState(
            t_s=self.t_s,
            tas_mps=r[_IX["tas_mps"]],
            alpha_rad=r[_IX["alpha_rad"]],
            beta_rad=r[_IX["beta_rad"]],
            phi_rad=r[_IX["phi_rad"]],
            theta_rad=r[_IX["theta_rad"]],
            psi_rad=r[_IX["psi_rad"]],
            gamma_rad=r[_IX["gamma_rad"]],
            altitude_m=r[_IX["altitude_m"]],
            p_radps=r[_IX["p_radps"]],
            q_radps=r[_IX["q_radps"]],
            r_radps=r[_IX["r_radps"]],
            thrust_N=r[_IX["thrust_N"]],
            elevator_rad=r[_IX["elevator_rad"]],
            i_h_rad=0.0,
            vs_mps=fdm["velocities/h-dot-fps"] * FT,
            aileron_rad=fdm["fcs/left-aileron-pos-rad"],
            rudder_rad=fdm["fcs/rudder-pos-rad"],
            rho_kgpm3=fdm["atmosphere/rho-slugs_ft3"] * RHO_SLUG_FT3,
            CL=CL,
            CD=CD,
            ground_contact=self.ground_contact,
            modes=self.autopilot.modes(self.pilot),
        )
