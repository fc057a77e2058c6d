"""The browser PFD's one frame reader, web/frame.js: every dotted path of its FRAME_FIELDS exists
in the `limits` object (docs/INTERFACES.md) as `sfe limits --json` writes it, and in
docs/limits.schema.json where that file exists; readFrame copies exactly those paths; and no other
module reads the raw message or a frame field outside the list."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
WEB = REPO / "web"
FRAME_JS = WEB / "frame.js"
SCHEMA = REPO / "docs" / "limits.schema.json"
# The modules that get the typed frame, and the names they give it.
FRAME_READERS = {
    **{p: ("frame",) for p in sorted((WEB / "instruments").glob("*.js"))},
    FRAME_JS: ("frame",),
    WEB / "pfd.js": ("frame", "f"),
    WEB / "panel.js": ("f",),
}


def frame_fields() -> list[str]:
    m = re.search(r"export const FRAME_FIELDS = Object\.freeze\(\[(.*?)\]\);", FRAME_JS.read_text(), re.S)
    assert m, "FRAME_FIELDS = Object.freeze([...]); not found in web/frame.js"
    fields = re.findall(r'"([^"]+)"', m.group(1))
    assert len(fields) == len(set(fields)), fields
    return fields


def value_at(obj: dict, path: str):
    for key in path.split("."):
        assert isinstance(obj, dict) and key in obj, f"{path!r}: no {key!r} in {obj!r}"
        obj = obj[key]
    return obj


def schema_has_path(schema: dict, path: str) -> bool:
    """Whether a JSON schema (pydantic's layout: `$defs`, `$ref`, optional fields as anyOf with null)
    declares the dotted property path."""

    def resolve(node: dict) -> dict:
        while "$ref" in node:
            ref = node["$ref"]
            assert ref.startswith("#/"), f"only local $ref are resolved: {ref}"
            node = schema
            for part in ref[2:].split("/"):
                node = node[part]
        return node

    def has(node: dict, keys: list[str]) -> bool:
        node = resolve(node)
        if not keys:
            return True
        branches = [b for k in ("anyOf", "oneOf", "allOf") for b in node.get(k, [])]
        if any(has(b, keys) for b in branches):
            return True
        props = node.get("properties", {})
        return keys[0] in props and has(props[keys[0]], keys[1:])

    return has(schema, path.split("."))


@pytest.fixture(scope="module")
def limits_frame() -> dict:
    out = subprocess.run(
        [sys.executable, "-m", "server.cli", "limits", "--V-mps", "75", "--gamma-deg", "0", "--json"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    return json.loads(out.stdout)


def test_frame_fields_exist_in_the_limits_object(limits_frame):
    fields = frame_fields()
    # the fields the tapes, the bank scale and the panel draw from are all listed
    assert {
        "state.ias_kt",
        "state.vs_fpm",
        "speed_tape.red",
        "vs_tape.amber",
        "bank.phi_max_deg",
        "status",
        "coefficients",
    } <= set(fields)
    assert limits_frame["schema"] == "sfe/limits/v1"
    for path in fields:
        value_at(limits_frame, path)


@pytest.mark.skipif(not SCHEMA.exists(), reason="docs/limits.schema.json not generated in this tree")
def test_frame_fields_exist_in_the_limits_schema():
    schema = json.loads(SCHEMA.read_text())
    missing = [p for p in frame_fields() if not schema_has_path(schema, p)]
    assert not missing, f"not in {SCHEMA.name}: {missing}"


def test_schema_path_resolution_follows_refs_and_optionals():
    """The resolver on a schema in pydantic's layout: nested models by $ref, an optional model as
    anyOf [$ref, null]."""
    schema = {
        "properties": {
            "status": {"type": "string"},
            "state": {"$ref": "#/$defs/State"},
            "bank": {"anyOf": [{"$ref": "#/$defs/Bank"}, {"type": "null"}]},
        },
        "$defs": {
            "State": {"properties": {"ias_kt": {"type": "number"}}},
            "Bank": {"properties": {"phi_max_deg": {"anyOf": [{"type": "number"}, {"type": "null"}]}}},
        },
    }
    for path in ("status", "state", "state.ias_kt", "bank.phi_max_deg"):
        assert schema_has_path(schema, path), path
    for path in ("state.vs_fpm", "speed_tape", "bank.amber_deg", "status.x"):
        assert not schema_has_path(schema, path), path


def field_accesses(path: Path, names: tuple[str, ...]) -> set[str]:
    """Dotted paths read from the variables `names` (`frame.state.ias_kt` -> "state.ias_kt")."""
    # without comments and quoted strings ("../frame.js"); template literals keep their ${...}
    text = re.sub(r"//[^\n]*|/\*.*?\*/|\"(?:[^\"\\\n]|\\.)*\"|'(?:[^'\\\n]|\\.)*'", "", path.read_text(), flags=re.S)
    pattern = rf"(?<![\w.])(?:{'|'.join(names)})\.([A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*)"
    return set(re.findall(pattern, text))


def listed(access: str, fields: list[str]) -> bool:
    """A listed field, an object above one (`state`), or a member of a listed value (`t_s.toFixed`)."""
    return any(f == access or f.startswith(access + ".") or access.startswith(f + ".") for f in fields)


def test_only_frame_js_reads_the_raw_message():
    fields = frame_fields()
    seen: set[str] = set()
    for module, names in FRAME_READERS.items():
        accesses = field_accesses(module, names)
        unlisted = sorted(a for a in accesses if not listed(a, fields))
        assert not unlisted, f"{module.relative_to(REPO)} reads {unlisted}, not in FRAME_FIELDS"
        seen |= accesses
    assert {"state.ias_kt", "speed_tape.red", "vs_tape.amber", "bank.phi_max_deg", "t_s"} <= seen
    # The WebSocket text is decoded in frame.js alone; pfd.js hands it over undecoded.
    for module in sorted(WEB.rglob("*.js")):
        if module != FRAME_JS:
            assert "JSON.parse" not in module.read_text(), f"{module.relative_to(REPO)} decodes a message"
    assert re.search(r"parseFrame\(ev\.data\)|onMessage\(ev\.data\)", (WEB / "pfd.js").read_text())


@pytest.mark.browser
def test_read_frame_copies_exactly_the_listed_fields(limits_frame):
    from playwright.sync_api import sync_playwright

    fields = frame_fields()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_page()
        page.set_content("<html><body></body></html>")
        # frame.js imports nothing, so it runs as an inline module.
        page.add_script_tag(content=FRAME_JS.read_text() + "\nwindow.__readFrame = readFrame;", type="module")
        page.wait_for_function("window.__readFrame !== undefined")
        typed, again = page.evaluate(
            "(m) => { const f = window.__readFrame(m); return [f, window.__readFrame(f)]; }", limits_frame
        )
        browser.close()
    expected: dict = {}
    for path in fields:
        *parents, last = path.split(".")
        node = expected
        for key in parents:
            node = node.setdefault(key, {})
        node[last] = value_at(limits_frame, path)
    assert typed == expected
    assert again == typed  # a typed frame reads back unchanged (window.__pfd.render takes either)
    assert "horizon_s" in limits_frame and "horizon_s" not in typed
