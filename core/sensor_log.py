"""Sensor logs as CSV (format: README.md, section Sensor logs).

One header row naming the columns (any order), one row per sample, SI units as the column names
say; `#` lines before the header carry metadata (`# key: value`). An empty field or `nan` is a
missing value. Reading checks everything a log from another simulator or a flight recorder could get
wrong and raises SensorLogError naming the column, row or time at fault.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.sensors import SAMPLE_FIELDS

# Columns the identification does not read; a log may leave them out (they are then NaN).
OPTIONAL_COLUMNS = ("theta_rad", "psi_rad")
REQUIRED_COLUMNS = tuple(c for c in SAMPLE_FIELDS if c not in OPTIONAL_COLUMNS)
MIN_SAMPLES = 50
MAX_NAN_RUN_S = 1.0


class SensorLogError(ValueError):
    """A sensor log that cannot be used; the message says what is wrong and where."""


@dataclass(frozen=True)
class SensorLog:
    samples: np.ndarray  # (n, len(SAMPLE_FIELDS)), SAMPLE_FIELDS order
    metadata: dict = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        t = self.samples[:, 0]
        return float(t[-1] - t[0])


def write_sensor_log(path: str | Path, samples: np.ndarray, metadata: dict | None = None) -> None:
    samples = np.asarray(samples, dtype=float)
    with open(path, "w", newline="") as fh:
        for key, value in (metadata or {}).items():
            fh.write(f"# {key}: {value}\n")
        w = csv.writer(fh)
        w.writerow(SAMPLE_FIELDS)
        for row in samples:
            w.writerow(["" if not math.isfinite(v) else f"{v:.10g}" for v in row])


def _parse_float(text: str, column: str, line: int) -> float:
    text = text.strip()
    if text == "" or text.lower() == "nan":
        return math.nan
    try:
        return float(text)
    except ValueError:
        raise SensorLogError(f"line {line}, column {column!r}: {text!r} is not a number") from None


def _longest_nan_run(t: np.ndarray, missing: np.ndarray) -> tuple[float, float, float]:
    """(duration, start, end) of the longest run of missing values, timed by the neighbouring samples."""
    best = (0.0, math.nan, math.nan)
    i, n = 0, missing.size
    while i < n:
        if not missing[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and missing[j + 1]:
            j += 1
        start = t[i - 1] if i > 0 else t[i]
        end = t[j + 1] if j + 1 < n else t[j]
        if end - start > best[0]:
            best = (float(end - start), float(t[i]), float(t[j]))
        i = j + 1
    return best


def read_sensor_log(
    path: str | Path, max_nan_run_s: float = MAX_NAN_RUN_S, min_samples: int = MIN_SAMPLES
) -> SensorLog:
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except FileNotFoundError:
        raise SensorLogError(f"{path}: no such file") from None
    except UnicodeDecodeError:
        raise SensorLogError(f"{path}: not a text (CSV) file") from None
    metadata, start = {}, 0
    while start < len(lines) and (lines[start].startswith("#") or not lines[start].strip()):
        key, _, value = lines[start].lstrip("#").partition(":")
        if key.strip():
            metadata[key.strip()] = value.strip()
        start += 1
    if start == len(lines):
        raise SensorLogError(f"{path}: no header row (expected the columns {', '.join(SAMPLE_FIELDS)})")
    reader = csv.reader(lines[start:])
    header = [h.strip() for h in next(reader)]
    unknown = [h for h in header if h not in SAMPLE_FIELDS]
    if unknown:
        raise SensorLogError(
            f"{path}: unknown column(s) {', '.join(map(repr, unknown))} "
            f"(allowed: {', '.join(SAMPLE_FIELDS)}; see README.md, section Sensor logs)"
        )
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise SensorLogError(f"{path}: duplicate column(s) {', '.join(map(repr, dup))}")
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise SensorLogError(
            f"{path}: missing required column(s) {', '.join(map(repr, missing))} "
            f"(required: {', '.join(REQUIRED_COLUMNS)}; see README.md, section Sensor logs)"
        )
    col = {h: i for i, h in enumerate(header)}
    rows = []
    for k, fields_ in enumerate(reader):
        line = start + 2 + k
        if not fields_ or all(not f.strip() for f in fields_):
            continue
        if len(fields_) != len(header):
            raise SensorLogError(f"{path}: line {line} has {len(fields_)} fields, the header has {len(header)}")
        rows.append([_parse_float(fields_[col[c]], c, line) if c in col else math.nan for c in SAMPLE_FIELDS])
    samples = np.array(rows, dtype=float).reshape(-1, len(SAMPLE_FIELDS))
    if samples.shape[0] < min_samples:
        raise SensorLogError(f"{path}: too few samples: {samples.shape[0]} rows (need at least {min_samples})")
    t = samples[:, 0]
    if not np.isfinite(t).all():
        bad = int(np.flatnonzero(~np.isfinite(t))[0])
        raise SensorLogError(f"{path}: column 't_s' is missing at data row {bad + 1}; every row needs a time")
    dt = np.diff(t)
    if (dt <= 0).any():
        k = int(np.flatnonzero(dt <= 0)[0])
        raise SensorLogError(
            f"{path}: time is not strictly increasing: t_s = {t[k + 1]:.6g} s at data row {k + 2} "
            f"follows t_s = {t[k]:.6g} s"
        )
    for j, c in enumerate(SAMPLE_FIELDS):
        if c not in col or c in OPTIONAL_COLUMNS:
            continue
        run, t0, t1 = _longest_nan_run(t, ~np.isfinite(samples[:, j]))
        if run > max_nan_run_s:
            raise SensorLogError(
                f"{path}: column {c!r} has no valid values from t = {t0:.6g} s to {t1:.6g} s "
                f"({run:.3g} s; at most {max_nan_run_s:g} s allowed)"
            )
    return SensorLog(samples=samples, metadata=metadata)
