"""`sfe serve --truth jsbsim:737` (issue 18): the server flies JSBSim's 737 as its truth, identifies it
on-line with the 737's aircraft file and shows its envelope. Through an icing step (lift 0.8, drag
1.2, applied to JSBSim's own lift and drag functions) the server needs less than one core of CPU
time to publish 20 frames per second (flying at 5x real time: its CPU time, not the wall clock of
a shared machine; the stream's own rate is printed), says `degraded` with `identification adapting` until the estimate has
settled, and then shows the identified lift scaled by the step and the low-speed limit risen by
the ratio the trim envelope predicts (sqrt(1 / 0.8): the stall speed at the same alpha_max). A
stabilizer event, which the JSBSim truth does not model, and an RCAM scenario it cannot trim are
refused with 422; the 737's own scenarios start."""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "server"))
from test_server_api import low_edge, next_frame, running_server  # noqa: E402

pytest.importorskip("jsbsim")


def cpu_s(pid: int) -> float:
    """User + system CPU time of a process (its threads: simulator, identification, frames, HTTP)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def frame_rate_hz(frames: list[dict]) -> float:
    """Frames per second on the stream's own publication stamps (wall_time_s)."""
    span = frames[-1]["wall_time_s"] - frames[0]["wall_time_s"]
    return (len(frames) - 1) / span


def test_serve_jsbsim_737_through_icing(tmp_path):
    with running_server(
        "--truth",
        "jsbsim:737",
        "--mode",
        "identified",
        "--speed",
        "5",
        wait_ok=False,
        env={"SFE_DB": str(tmp_path / "none.npz")},
    ) as s:
        assert "truth jsbsim:737" in s.stdout and "scenario 737_nominal" in s.stdout
        with s.stream() as ws:
            before: list[dict] = []
            frame, _ = next_frame(
                ws,
                lambda f: (
                    before.append(f) is None
                    and f["source"] == "identified"
                    and f["status"] == "ok"
                    and f["envelope_source"] == "exact"
                    and abs(f["state"]["gamma_deg"]) < 1.0
                ),
                120.0,
            )
            assert frame["status_reasons"] == [] and frame["state"]["tas_mps"] == pytest.approx(130.0, abs=5.0)
            a0, c0 = low_edge(frame["speed_tape"]["amber"]), frame["coefficients"]
            cpu0, seq0 = cpu_s(s.proc.pid), frame["seq"]
            r = s.post("/api/inject", {"kind": "aero_scale", "lift": 0.8, "drag": 1.2})
            assert r.status_code == 200
            t_inject = r.json()["t_s"]
            flagged, _ = next_frame(ws, lambda f: "identification adapting" in f["status_reasons"], 10.0)
            # within two identification periods (0.5 s of wall time each, 2.5 s of flight at 5x)
            assert flagged["status"] == "degraded" and flagged["t_s"] - t_inject <= 5.0
            during: list[dict] = []
            settled, _ = next_frame(
                ws, lambda f: during.append(f) is None and "identification adapting" not in f["status_reasons"], 60.0
            )
            assert all(f["status"] != "ok" for f in during[:-1])
            after: list[dict] = []
            final, _ = next_frame(
                ws,
                lambda f: (
                    after.append(f) is None
                    and f["t_s"] > t_inject + 32.0
                    and f["status"] == "ok"
                    and f["envelope_source"] == "exact"
                    and abs(f["state"]["gamma_deg"]) < 1.0
                ),
                60.0,
            )
            cpu_per_frame = (cpu_s(s.proc.pid) - cpu0) / (final["seq"] - seq0)
        refused = s.post("/api/inject", {"kind": "stabilizer", "i_h_deg": -6.0})
        assert refused.status_code == 422 and "stabilizer" in refused.json()["detail"][0]["message"]
        assert s.post("/api/scenario", {"name": "737_icing"}).status_code == 200
        assert s.post("/api/scenario", {"name": "icing"}).status_code == 422  # 75 m/s: no 737 trim
        assert s.post("/api/reset").json()["started"] == "737_nominal"
        c1, a1 = final["coefficients"], low_edge(final["speed_tape"]["amber"])
        rates = [frame_rate_hz(fs) for fs in (before, during, after) if len(fs) > 20]
        print(
            f"737 on JSBSim: CL0 {c0['CL0']:.4f} -> {c1['CL0']:.4f}, CLa {c0['CLa']:.3f} -> {c1['CLa']:.3f}; "
            f"amber low edge {a0:.1f} -> {a1:.1f} kt (ratio {a1 / a0:.3f}, predicted {math.sqrt(1 / 0.8):.3f}); "
            f"adapting {flagged['t_s'] - t_inject:.2f} -> {settled['t_s'] - t_inject:.2f} s after the step; "
            f"stream rates {[round(x, 1) for x in rates]} Hz; server CPU {cpu_per_frame * 1e3:.1f} ms per frame"
        )
        assert c1["CL0"] / c0["CL0"] == pytest.approx(0.8, abs=0.05)
        assert c1["CLa"] / c0["CLa"] == pytest.approx(0.8, abs=0.08)
        assert a1 / a0 == pytest.approx(math.sqrt(1 / 0.8), rel=0.03)
        assert cpu_per_frame < 1.0 / 20.0
    assert s.exit_code is not None
