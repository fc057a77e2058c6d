"""`sfe identify`: Bayesian identification of the force and moment coefficients from a sensor log
(seed 000 eq. 11-18; columns in README.md, section Sensor logs)."""
from __future__ import annotations

from core.rcam.parameters import FORCE_COEFFICIENTS, MOMENT_COEFFICIENTS, load_rcam
from core.identification import identify_samples
from core.sensor_log import MAX_NAN_RUN_S, read_sensor_log

from server.commands.common import bounded, print_json


def register(sub) -> None:
    p = sub.add_parser("identify", help="identify c and m (with uncertainty and evidence) from a sensor log")
    p.add_argument("log", metavar="LOG.csv", help="sensor log (CSV)")
    p.add_argument("--json", action="store_true", help="print the sfe/identify/v1 JSON object")
    p.add_argument("--block-s", type=bounded(0.005, 5.0, "s"), default=0.05,
                   help="rows are summed over blocks of this length (default 0.05)")
    p.add_argument("--max-nan-run-s", type=bounded(0.0, 3600.0, "s"), default=MAX_NAN_RUN_S,
                   help=f"longest allowed run of missing values in a column (default {MAX_NAN_RUN_S:g})")
    p.set_defaults(func=run)


def run(args) -> int:
    log = read_sensor_log(args.log, max_nan_run_s=args.max_nan_run_s)
    result = identify_samples(load_rcam(), log.samples, block_s=args.block_s)
    if args.json:
        print_json(result.as_dict())
        return 0
    print(f"{args.log}: {result.n_samples} samples over {result.window_s:.1f} s, "
          f"MAP {'converged' if result.converged else 'NOT converged'}")
    for names, values, sigmas in ((FORCE_COEFFICIENTS, result.c, result.c_sigma),
                                  (MOMENT_COEFFICIENTS, result.m, result.m_sigma)):
        for n, v, s in zip(names, values, sigmas):
            print(f"  {n:6s} = {v: .5f} +- {s:.5f} (1 sigma)")
    print(f"  log evidence: force model {result.log_evidence:.2f}, moment model {result.m_log_evidence:.2f}")
    return 0
