"""The display server's loop for the damaged Citation II (seed 001; `sfe serve --aircraft citation`).

The threads, supervision, watchdog and publishing are server/runtime.py's `Runtime`; what differs is
the aircraft: its truth (core/citation/simulator.py), its envelope (the alpha-theta-q and beta-r sets
kept current by core/citation/live_envelopes.py from the envelope database and exact solves), and
its frame (core/estimator/citation_frame.py: pitch, sideslip and yaw-rate limits, the speed tape's
trim limits).

The damage is known to the estimator, as seed 001 assumes (its Sec. I leaves damage detection and
assessment to other work): the frame's `damage.source` is `known` and the sets are looked up at the
truth's tail loss, Mach and altitude. Beyond the paper the loss is also estimated from the sensor
samples (core/citation/damage_estimate.py: Cn_beta and Cn_r identified and mapped to a tip loss),
shown beside the known one (`damage.estimated_percent`); the truth flies a small rudder multisine
(1.5 deg peak) for it. The coefficients are the truth's (`source: oracle`).

The envelope database (core/citation/online.py `product_cases`, in `product_store_path()`) is opened
at start where the store holds it; cases missing from it are solved in a low-priority child process
(`python -m core.citation.online STORE MACH ALTITUDE`, the cases nearest the flight first: about
4 minutes on one core), started once the exact solves have compiled, and the store is reopened
when it ends. Until then the exact solves alone give the sets.
"""

from __future__ import annotations

import logging
import sys
import time

from core.citation.live_envelopes import CitationEnvelopes
from core.citation.online import SAFE_HORIZON_S, open_product_database, product_store_path
from core.citation.params import load_citation
from core.estimator.citation_frame import citation_frame
from core.estimator.frame import LimitsFrame
from core.estimator.pipeline import FlightState
from core.scenario import Scenario
from server.database_build import DatabaseBuild
from server.runtime import Runtime, RuntimeConfig

log = logging.getLogger("sfe.runtime")


class CitationRuntime(Runtime):
    """`Runtime` flying the damaged Citation II (module docstring)."""

    envelopes: CitationEnvelopes  # type: ignore[assignment]  # the Citation's, from _envelope_manager

    def __init__(self, config: RuntimeConfig, publish):
        super().__init__(config, publish)
        self.mode = "oracle"  # the damage known, the coefficients the truth's (module docstring)

    def _aircraft_parameters(self):
        return load_citation()

    def _envelope_manager(self) -> CitationEnvelopes:  # type: ignore[override]
        env = CitationEnvelopes(self.config.exact_solve, on_solved=self._wake.set)
        path = self.config.value_db_path or product_store_path()
        try:
            env.attach_database(open_product_database(path))
            log.info("Citation envelope database loaded from %s", path)
        except (OSError, ValueError) as err:
            log.warning("no Citation envelope database at %s (%s): envelopes from exact solves", path, err)
        if self.config.build_database:
            self._db_path = str(path)
            self._db_build_pending = str(path)  # solves only the cases the store lacks
        return env

    def _database_build(self, path) -> DatabaseBuild:
        from core.atmosphere import speed_of_sound

        start = self.scenario.initial  # the cases nearest the flight first
        near = (str(start.tas_mps / float(speed_of_sound(start.altitude_m))), str(start.altitude_m))
        return DatabaseBuild(
            path, command=[sys.executable, "-m", "core.citation.online", str(path), *near], read=open_product_database
        )

    def _use_built_database(self, db, build: DatabaseBuild) -> None:
        self.envelopes.attach_database(db)
        log.info("Citation envelope database ready in %.0f s and in use", time.monotonic() - build.started)

    def _new_simulator(self, scenario: Scenario) -> None:
        from core.citation.simulator import CitationSimulator

        if scenario.aircraft != "citation":
            raise ValueError(f"the server flies the Citation; scenario {scenario.name!r} is for {scenario.aircraft!r}")
        from core.citation.damage_estimate import DamageEstimator

        # the rudder multisine on: the damage estimate needs the yaw motion it excites (module docstring)
        sim = CitationSimulator(scenario, seed=self.config.seed, rate_hz=self.config.sim_rate_hz, excitation=True)
        with self._lock:
            self.damage_estimator = DamageEstimator()
        self._install(sim, scenario)

    def _sensed(self, rows: list) -> None:
        self.damage_estimator.add(self.sim.sensor_row())

    def compute_frame(self, now: float) -> LimitsFrame:
        with self._lock:
            truth = self.sim.truth()
            model = self.sim.model()
            estimated = self.damage_estimator.estimate()
            scenario = self.scenario
            events, count = list(self.sim.events_applied), self.sim.events_count
        state = FlightState.from_truth(truth)
        view = self.envelopes.update(truth.mach, truth.altitude_m, truth.tail_loss_percent, now)
        frame = citation_frame(
            t_s=truth.t_s,
            state=state,
            q_radps=truth.q_radps,
            model=model,
            view=view,
            scenario_name=scenario.name,
            events_applied=events,
            events_count=count,
            settings=self.config.frame,
            horizon_s=SAFE_HORIZON_S,
            estimated_damage=estimated,
        )
        status, reasons = self.status_filter(frame.status, frame.status_reasons, now)
        return frame.model_copy(update={"status": status, "status_reasons": reasons})
