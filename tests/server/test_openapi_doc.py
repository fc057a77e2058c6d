"""Issue 16 (API documentation) and issue 17 item 6: what `/openapi.json` says, read in-process
from `create_app()` (the document does not depend on the running loop)."""

from __future__ import annotations

import pytest
from pydantic import TypeAdapter

from server.api_models import INJECT_KINDS, InjectRequest, ScenarioRequest
from server.app import ServerConfig, create_app

ERROR_REF = "#/components/schemas/ErrorBody"
CONTROL = {"200", "400", "401", "403", "413", "415", "422"}
EXPECTED_STATUSES = {
    ("/api/health", "get"): {"200", "400"},
    ("/api/limits", "get"): {"200", "400", "503"},
    ("/api/scenarios", "get"): {"200", "400"},
    ("/api/scenario", "post"): CONTROL,
    ("/api/inject", "post"): CONTROL | {"409"},
    ("/api/reset", "post"): CONTROL,
}


@pytest.fixture(scope="module")
def doc() -> dict:
    return create_app().openapi()


def test_every_route_documents_each_status_with_the_one_error_body(doc):
    documented = {
        (path, method): set(op["responses"]) for path, ops in doc["paths"].items() for method, op in ops.items()
    }
    assert documented == EXPECTED_STATUSES
    for path, ops in doc["paths"].items():
        for method, op in ops.items():
            assert op.get("description"), (path, method)
            for status, response in op["responses"].items():
                schema = response["content"]["application/json"]["schema"]
                if status.startswith("4") or status.startswith("5"):
                    assert schema == {"$ref": ERROR_REF}, (path, method, status)
                    example = response["content"]["application/json"]["example"]
                    assert example["schema"] == "sfe/error/v1"
    assert not {"HTTPValidationError", "ValidationError"} & set(doc["components"]["schemas"])


def test_every_field_is_described(doc):
    undescribed = [
        f"{name}.{prop}"
        for name, schema in doc["components"]["schemas"].items()
        for prop, spec in schema.get("properties", {}).items()
        if not spec.get("description")
    ]
    assert undescribed == []


def test_an_example_per_event_kind_and_each_is_valid(doc):
    body = doc["paths"]["/api/inject"]["post"]["requestBody"]["content"]["application/json"]
    examples = {name: e["value"] for name, e in body["examples"].items()}
    assert sorted(e["kind"] for e in examples.values()) == sorted(INJECT_KINDS)
    adapter = TypeAdapter(InjectRequest)
    for value in examples.values():
        assert adapter.validate_python(value).kind == value["kind"]
    scenario_body = doc["paths"]["/api/scenario"]["post"]["requestBody"]["content"]["application/json"]
    for e in scenario_body["examples"].values():
        ScenarioRequest.model_validate(e["value"])


def test_cross_field_rules_are_in_the_schema(doc):
    schemas = doc["components"]["schemas"]
    assert schemas["ScenarioRequest"]["oneOf"] == [{"required": ["name"]}, {"required": ["scenario"]}]
    for kind_model in (n for n in schemas if n.startswith("Inject") and n.endswith("Event")):
        at_s = schemas[kind_model]["properties"]["at_s"]
        assert at_s["const"] == 0 and at_s["minimum"] == at_s["maximum"] == 0, kind_model
    assert schemas["RcamScenario"]["properties"]["aircraft"]["const"] == "rcam"
    inject = doc["paths"]["/api/inject"]["post"]["requestBody"]["content"]["application/json"]["schema"]
    assert inject["discriminator"]["propertyName"] == "kind"
    assert sorted(inject["discriminator"]["mapping"]) == sorted(INJECT_KINDS)


def test_the_bearer_scheme_is_documented_when_a_token_is_set():
    doc = create_app(ServerConfig(token="t")).openapi()
    assert doc["components"]["securitySchemes"] == {"bearer": {"type": "http", "scheme": "bearer"}}
    assert all(ops["post"]["security"] == [{"bearer": []}] for ops in doc["paths"].values() if "post" in ops)
    assert all("security" not in ops["get"] for ops in doc["paths"].values() if "get" in ops)
