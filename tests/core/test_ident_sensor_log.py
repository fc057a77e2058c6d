"""Sensor logs: CSV round trip, clear errors for bad logs, and the `sfe simulate` / `sfe identify` CLI."""

import numpy as np
import pytest

from core.identification import identify_samples, truth_fit
from core.rcam.parameters import IDENTIFIED_FORCE_COEFFICIENTS
from core.rcam.truth.simulator import Simulator
from core.scenario import load_scenario
from core.sensor_log import SensorLogError, read_sensor_log, write_sensor_log
from core.sensors import SAMPLE_FIELDS
from server.cli import main

COL = {f: i for i, f in enumerate(SAMPLE_FIELDS)}


@pytest.fixture(scope="module")
def samples():
    return Simulator(load_scenario("nominal"), seed=4).record(20.0).sensors


def _write(path, samples, header=SAMPLE_FIELDS, drop=()):
    keep = [i for i, c in enumerate(header) if c not in drop]
    with open(path, "w") as fh:
        fh.write(",".join(header[i] for i in keep) + "\n")
        for row in samples:
            fh.write(",".join("" if np.isnan(row[i]) else repr(float(row[i])) for i in keep) + "\n")


def test_round_trip_preserves_samples_and_metadata(tmp_path, samples):
    path = tmp_path / "log.csv"
    write_sensor_log(path, samples, {"scenario": "nominal", "seed": 4})
    log = read_sensor_log(path)
    np.testing.assert_allclose(log.samples, samples, rtol=1e-9)
    assert log.metadata == {"scenario": "nominal", "seed": "4"}


def test_columns_in_any_order_and_optional_columns_may_be_absent(rcam, tmp_path, samples):
    order = list(reversed(SAMPLE_FIELDS))
    path = tmp_path / "shuffled.csv"
    _write(path, samples[:, [COL[c] for c in order]], header=order, drop=("psi_rad", "theta_rad"))
    log = read_sensor_log(path)
    assert np.isnan(log.samples[:, COL["psi_rad"]]).all()
    np.testing.assert_allclose(identify_samples(rcam, log.samples).c, identify_samples(rcam, samples).c, rtol=1e-9)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda s, h: (s, h[:2] + ("airspeed_kt",) + h[3:]), "unknown column.*airspeed_kt.*allowed"),
        (
            lambda s, h: (s[:, [i for i in range(len(h)) if h[i] != "q_radps"]], tuple(x for x in h if x != "q_radps")),
            "missing required column.*q_radps",
        ),
        (lambda s, h: (s[:30], h), "too few samples: 30 rows"),
        (lambda s, h: (np.concatenate([s[:100], s[99:]]), h), "not strictly increasing.*row 101"),
    ],
)
def test_bad_logs_give_clear_errors(tmp_path, samples, mutate, message):
    s, h = mutate(samples.copy(), SAMPLE_FIELDS)
    path = tmp_path / "bad.csv"
    _write(path, s, header=h)
    with pytest.raises(SensorLogError, match=message):
        read_sensor_log(path)


def test_nan_run_longer_than_allowed_names_the_column_and_time(tmp_path, samples):
    s = samples.copy()
    s[500:700, COL["alpha_rad"]] = np.nan  # 2 s gap
    path = tmp_path / "gap.csv"
    _write(path, s)
    with pytest.raises(SensorLogError, match=r"'alpha_rad' has no valid values from t = 5.01 s to 7 s"):
        read_sensor_log(path)
    assert read_sensor_log(path, max_nan_run_s=3.0).samples.shape == s.shape


def test_non_numeric_field_names_line_and_column(tmp_path, samples):
    path = tmp_path / "text.csv"
    _write(path, samples)
    lines = path.read_text().splitlines()
    fields = lines[10].split(",")
    fields[COL["thrust_N"]] = "full"
    lines[10] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(SensorLogError, match=r"line 11, column 'thrust_N': 'full' is not a number"):
        read_sensor_log(path)


def test_cli_simulate_then_identify(rcam, identified_log):
    out, _ = identified_log("nominal", 30.0, 2)
    assert out["schema"] == "sfe/identify/v1"
    assert set(out["c"]) == {"CD0", "CDa", "CDa2", "CL0", "CLa"} == set(out["c_sigma"])
    assert set(out["m"]) == {"Cm0", "Cma", "Cmq", "Cmde", "Cm_ih", "Cm_T"} == set(out["m_sigma"])
    assert np.isfinite(out["log_evidence"]) and out["converged"]
    assert set(out["lift_model"]) == {"CL0", "CLa", "CL_de", "CL_q", "CL_ih"} == set(out["lift_model_sigma"])
    # the same flight again in memory: its truth's CL, CD give the effective coefficients (eq. 6-7
    # with the tail's lift): the drag polar in c, the lift as regressed in lift_model
    rec = Simulator(load_scenario("nominal"), seed=2).record(30.0)
    theta = dict(zip(IDENTIFIED_FORCE_COEFFICIENTS, truth_fit(rcam, rec.truth, rec.CL, rec.CD), strict=True))
    for name, value in theta.items():
        where, sigma = ("c", "c_sigma") if name.startswith("CD") else ("lift_model", "lift_model_sigma")
        assert abs(out[where][name] - value) < 3.0 * out[sigma][name], name


def test_cli_bad_log_exits_2_with_the_reason(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("t_s,tas_mps\n0.0,75\n")
    assert main(["identify", str(path)]) == 2
    assert "missing required column" in capsys.readouterr().err
