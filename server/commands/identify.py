"""`sfe identify`: Bayesian identification of the force and moment coefficients from a sensor log
(seed 000 eq. 11-18; columns in README.md, section Sensor logs) with the mass, geometry, inertia and
priors of --aircraft (core.aircraft), split at the changes the on-line
identifier detects (core.identification.change), one estimate per segment."""

from __future__ import annotations

from core.sensor_log import MAX_NAN_RUN_S, read_sensor_log
from server.commands.common import add_aircraft_argument, bounded, print_json


def register(sub) -> None:
    p = sub.add_parser(
        "identify",
        help="identify c and m (with uncertainty and evidence) from a sensor log, per segment between detected changes",
    )
    p.add_argument("log", metavar="LOG.csv", help="sensor log (CSV)")
    add_aircraft_argument(p)
    p.add_argument(
        "--one-segment",
        action="store_true",
        help="identify the whole log as one aircraft, without change detection (a foreign aircraft's "
        "unmodelled terms, e.g. elevator lift, can look like changes to the detector)",
    )
    p.add_argument("--json", action="store_true", help="print the sfe/identify/v1 JSON object")
    p.add_argument(
        "--block-s",
        type=bounded(0.005, 5.0, "s"),
        default=0.05,
        help="rows are summed over blocks of this length (default 0.05)",
    )
    p.add_argument(
        "--max-nan-run-s",
        type=bounded(0.0, 3600.0, "s"),
        default=MAX_NAN_RUN_S,
        help=f"longest allowed run of missing values in a column (default {MAX_NAN_RUN_S:g})",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    from core.identification.online import LIFT_MODEL, MIN_WINDOW_S, Segment, identify_samples, identify_segments
    from core.rcam.parameters import FORCE_COEFFICIENTS, MOMENT_COEFFICIENTS, load_aircraft
    from core.sensors import SAMPLE_FIELDS

    log = read_sensor_log(args.log, max_nan_run_s=args.max_nan_run_s)
    t = log.samples[:, SAMPLE_FIELDS.index("t_s")]
    if t[-1] - t[0] < MIN_WINDOW_S:
        raise ValueError(
            f"{args.log} spans {t[-1] - t[0]:.2f} s; identification needs a log of at least {MIN_WINDOW_S:g} s"
        )
    params = load_aircraft(args.aircraft)
    segments = (
        [Segment(float(t[0]), float(t[-1]), identify_samples(params, log.samples, block_s=args.block_s), False)]
        if args.one_segment
        else identify_segments(params, log.samples, block_s=args.block_s)
    )
    last = segments[-1].result
    if args.json:
        # the top-level fields are the last segment's (the aircraft as it is at the end of the log)
        print_json(
            {
                **last.as_dict(),
                "change_points_s": [s.t_start_s for s in segments[1:]],
                "segments": [s.as_dict() for s in segments],
            }
        )
        return 0
    changes = ", ".join(f"{s.t_start_s:.2f}" for s in segments[1:]) or "none"
    print(
        f"{args.log} (aircraft {params.name}): {log.samples.shape[0]} samples over {t[-1] - t[0]:.1f} s; changes detected at t = "
        f"{changes} s; {len(segments)} segment{'s' * (len(segments) > 1)}"
    )
    for seg in segments:
        r = seg.result
        kind = f" (transition: under {MIN_WINDOW_S:g} s between two changes)" if seg.transition else ""
        print(
            f"segment {seg.t_start_s:.2f} - {seg.t_end_s:.2f} s{kind}: {r.n_samples} samples, "
            f"MAP {'converged' if r.converged else 'NOT converged'}"
        )
        for title, names, values, sigmas in (
            ("polar (lift trimmed)", FORCE_COEFFICIENTS, r.c, r.c_sigma),
            ("lift as regressed", LIFT_MODEL, r.theta[3:], r.theta_sigma[3:]),
            ("pitching moment", MOMENT_COEFFICIENTS, r.m, r.m_sigma),
        ):
            print(f"  {title}:")
            for n, v, s in zip(names, values, sigmas):
                print(f"    {n:6s} = {v: .5f} +- {s:.5f} (1 sigma)")
        print(f"  log evidence: force model {r.log_evidence:.2f}, moment model {r.m_log_evidence:.2f}")
    return 0
