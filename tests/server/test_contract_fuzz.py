"""Issue 17 item 6: the server and its own OpenAPI document agree, under a schema fuzzer.

schemathesis reads `/openapi.json` of a running `sfe serve` (oracle mode, no envelope
computations: the contract is under test, not the limits) and sends every operation positive data
(what the schema allows) and negative data (what it forbids). Every answer must be no 5xx, a
documented status with a documented content type and body, and a 4xx for every request the
schema forbids; and a rejected request must change nothing.

"Nothing changed" is read from the frames: before each request the server flies a quiet inline
scenario (no events, a day long), so that a reset, a scenario start or an injection that got
through would show in `scenario.name` / `scenario.events_applied`. Reading it waits for two frames
(40-80 ms, most of a request's cost: 775 POSTs took 70 s checked one by one), so rejections are
checked together: every REJECTIONS_PER_CHECK of them, before every request that may be accepted
(all but the negative data) and at the module's end; a failure names the batch.
"""

from __future__ import annotations

import httpx
import pytest
import schemathesis
from schemathesis import GenerationMode
from schemathesis.checks import (
    content_type_conformance,
    negative_data_rejection,
    not_a_server_error,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)
from test_security import scenario_state
from test_server_api import running_server

pytestmark = pytest.mark.slow

# per generation mode, beside the schema's examples and its edge cases (coverage); 6 rather than 10
# for the suite's 15-minute budget (78 s of it at 10)
EXAMPLES_PER_OPERATION = 6
QUIET = {"scenario": {"name": "fuzz_quiet", "duration_s": 86400.0}}
CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_schema_conformance,
    response_headers_conformance,
    negative_data_rejection,
]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    db = tmp_path_factory.mktemp("nodb") / "none.npz"
    with running_server("--mode", "oracle", "--no-exact", wait_ok=False, env={"SFE_DB": str(db)}) as s:
        yield s


@pytest.fixture(scope="module")
def api_schema(server):
    quiet(server.http)
    schema = schemathesis.openapi.from_url(f"{server.url}/openapi.json")
    schema.config.update(base_url=server.url)
    schema.config.generation.update(
        modes=[GenerationMode.POSITIVE, GenerationMode.NEGATIVE], max_examples=EXAMPLES_PER_OPERATION
    )
    return schema


QUIET_STATE = {"name": "fuzz_quiet", "events_applied": [], "events_count": 0}
REJECTIONS_PER_CHECK = 10


@pytest.fixture(scope="module")
def unchecked(server):
    """The rejected requests since the state was last read; read once more at the module's end."""
    rejected: list[str] = []
    yield rejected
    check_unchanged(server.http, rejected)


def check_unchanged(http: httpx.Client, rejected: list[str]) -> None:
    if rejected:
        state = scenario_state(http)
        assert state == QUIET_STATE, f"one of these rejected requests changed the state to {state}: {rejected}"
        rejected.clear()


def quiet(http: httpx.Client) -> None:
    """Fly the quiet scenario (if a request got it off) and check the frames show it."""
    if scenario_state(http) != QUIET_STATE:
        assert http.post("/api/scenario", json=QUIET).status_code == 200
        assert scenario_state(http) == QUIET_STATE


schema = schemathesis.pytest.from_fixture("api_schema")


@schema.parametrize()
def test_every_answer_follows_the_contract_and_rejections_change_nothing(case, server, unchecked):
    if case.method != "POST":  # GETs change nothing whatever they answer
        case.call_and_validate(checks=CHECKS)
        return
    if case.meta is None or case.meta.generation.mode is not GenerationMode.NEGATIVE:
        check_unchanged(server.http, unchecked)  # before a request that may change the state
    response = case.call_and_validate(checks=CHECKS)  # negative data accepted fails here
    if response.status_code < 400:
        assert not unchecked, f"accepted {case.method} {case.path} {case.body!r} after unchecked rejections"
        quiet(server.http)  # what it started, undone for the next request
    else:
        unchecked.append(f"{case.method} {case.path} {case.body!r} -> {response.status_code}")
        if len(unchecked) >= REJECTIONS_PER_CHECK:
            check_unchanged(server.http, unchecked)
