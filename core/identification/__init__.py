"""Bayesian identification of the reduced model's coefficients from sensor data (seed 000 Sec. 2.1.2,
eq. 11-18; closed forms of literature section 1.3).

Three linear-Gaussian measurement processes, all linear in the unknowns:

* state process (eq. 15), midpoint Euler on x = (V, gamma):
      x(k+1) - x(k) - h f0(x~, u~) = h G(x~, u~) c + tau,   tau ~ N(0, h S^-1)
  f0, G of eq. 9 (core.rcam.vgamma) with the thrust kept at its exact projection (T cos(alpha) cos(beta)
  along the path, T sin(alpha) normal to it): T and alpha are known inputs, so this costs nothing and
  removes eq. 3-4's small-angle bias (about 1 % of CL) without touching the linearity in c.
* accelerometer process: forces from the specific forces (eq. 11), the aerodynamic X force being
  m A_x - T (eq. 12 prints T - X_tot; with X_tot = m A_x including thrust the physical aerodynamic
  force is X_tot - T), rotated to the aerodynamic frame (eq. 13, with the standard order R_z(beta) R_y(alpha):
  eq. 13 prints R_y(alpha) R_z(beta), identical at beta = 0) -> x_a = [C_D, C_L] = A theta + tau_a.
* moment process: C_m from eq. 14 with qdot from the gyro, regressed on eq. 10's
  M = [1, alpha, q c/V, delta_e, i_h, T / (qbar d_eng^2)] -> m, scalar precision S_m.

The force unknowns are theta = [c, CL_de, CL_q, CL_ih]: eq. 6-7's polar c with the tail's lift
(elevator, pitch rate, stabilizer) beside eq. 7, in both force processes, so that a manoeuvre or a
new trim does not read as a new polar; the envelope's c is the lift trimmed by the moment model
(`trim_lift`, module docstring there).

Rows are summed over blocks of `block_s` (default 0.05 s): the same processes aggregated over the
block (the state noise covariance scales with the block duration, the others with the sample count).
Summing keeps the information but divides the errors-in-variables bias that regressor noise
(alpha, V) causes by the number of samples per block; the qdot of the moment process telescopes to
(q_end - q_start) / duration, so gyro noise is not amplified by differentiation.

The accelerometer precision S_a is diagonal by default (`accel_precision="full"` gives the paper's
full matrix): the lift row's residual holds what the model lacks (another aircraft's tabulated
polar), which is deterministic, not noise; through the CD-CL noise correlation (common airspeed and alpha noise) a
full S_a lets it leak into the drag estimates (measured on 50 seeds: 2-sigma coverage of the drag
coefficients 86 % full, 93 % on 600 noise draws diagonal). The state precision S is diagonal by
default for the same reason (`state_precision="full"` gives eq. 16's 2x2 matrix): the gamma row
carries the lift misfit of an aircraft whose polar is not the model's, and a full S couples it into
the drag coefficients (JSBSim's 737, whose elevator lift the tail's terms take, keeps its drag
within 2 sigma under either, tests/core/test_ident_jsbsim.py).

Model-structure error: the force posterior is widened by the disagreement between the joint
estimate and each process's own (posterior.structure_disagreements), beyond what their noise
explains; while the reduced model fits (the RCAM) it is unchanged. The on-line identifier averages
the signed disagreements over its updates first (online.STRUCTURE_SMOOTHING_S).

Each block contributes sufficient statistics (sums of H^T H, H^T y, y y^T per output pair); the
MAP (eq. 18) is found by block-coordinate ascent over the coefficients and the noise precisions
with conjugate priors (Gaussian on c and m, Gamma on the diagonal S and S_a or Wishart on full ones,
Gamma = 1-D Wishart on S_m),
every step an exact maximiser; the posterior covariance is Lambda^-1 and the log model evidence
the closed form of literature 1.3 at the estimated precisions. OnlineIdentifier keeps running sums
of the statistics over a sliding window of blocks, so an update costs a few block-coordinate
iterations of 5x5 / 6x6 solves, whatever the window length.

Modules: `processes` (rows of the three processes, block statistics), `posterior` (MAP, covariance,
evidence), `trim_lift` (the trimmed polar the envelope flies, from theta and m), `change` (detection of an abrupt change: Bayes factor of "a change at tau" against "one
model" over the same statistics), `monitor` (the sequential CUSUM test of every block's innovations
against the current posterior, between updates), `online` (sliding window that restarts after a change, batch
identification of a log and of its segments between changes, the truth's effective fit).
"""

from core.identification.change import ChangeDetection, ChangePoint
from core.identification.monitor import Alarm, InnovationMonitor, SequentialTest
from core.identification.online import (
    IdentificationResult,
    OnlineIdentifier,
    Segment,
    identify_samples,
    identify_segments,
    truth_fit,
)
from core.identification.posterior import (
    IdentificationPrior,
    MapSolution,
    gaussian_posterior,
    log_posterior,
    map_estimate,
    structure_disagreements,
    widened_covariance,
)
from core.identification.processes import (
    BlockStats,
    ProcessStats,
    accelerometer_rows,
    block_stats,
    moment_rows,
    process_stats,
    state_rows,
    tail_regressors,
)
from core.identification.trim_lift import trim_elevator, trimmed_polar

__all__ = [
    "Alarm",
    "BlockStats",
    "ChangeDetection",
    "ChangePoint",
    "IdentificationPrior",
    "IdentificationResult",
    "InnovationMonitor",
    "MapSolution",
    "OnlineIdentifier",
    "ProcessStats",
    "Segment",
    "SequentialTest",
    "accelerometer_rows",
    "block_stats",
    "gaussian_posterior",
    "identify_samples",
    "identify_segments",
    "log_posterior",
    "map_estimate",
    "moment_rows",
    "process_stats",
    "state_rows",
    "structure_disagreements",
    "widened_covariance",
    "tail_regressors",
    "trim_elevator",
    "trimmed_polar",
    "truth_fit",
]
