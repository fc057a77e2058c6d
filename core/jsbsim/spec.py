"""`--truth` specs: 'rcam' (the RCAM 6-DOF, core/rcam/truth), 'citation' (the damaged Citation II,
core/citation/simulator.py; `sfe serve --aircraft citation`) or 'jsbsim:NAME' (JSBSim's aircraft NAME,
core/jsbsim/truth.py), the aircraft that describes each and its nominal scenario. Imports
nothing heavy: the commands' parsers and the server's configuration use it."""

from __future__ import annotations

TRUTH_PREFIX = "jsbsim:"
CITATION = "citation"  # the seed 001 aircraft: its own truth, envelope and frame (server/citation_runtime.py)


def truth_model(spec: str) -> str | None:
    """The JSBSim model of a `--truth` spec ('jsbsim:737' -> '737'), None for 'rcam' and 'citation'."""
    if spec in ("rcam", CITATION):
        return None
    if spec.startswith(TRUTH_PREFIX) and len(spec) > len(TRUTH_PREFIX):
        return spec[len(TRUTH_PREFIX) :]
    raise ValueError(f"--truth {spec!r}: allowed are 'rcam', 'citation' and 'jsbsim:NAME' (a JSBSim aircraft)")


def truth_aircraft(spec: str) -> str:
    """The aircraft that describes a truth: 'rcam', 'citation', or the JSBSim model's name."""
    return CITATION if spec == CITATION else truth_model(spec) or "rcam"


def nominal_scenario(spec: str) -> str:
    """The scenario a truth starts and resets to: `nominal` (the RCAM's, at 75 m/s), or the JSBSim
    aircraft's own `NAME_nominal` where one is shipped (a 737 cannot fly the RCAM's approach speed
    clean); else `nominal` too, which fails with the trim's message if the aircraft cannot fly it."""
    from core.scenario import scenario_dir

    if spec == CITATION:
        return "citation_nominal"
    model = truth_model(spec)
    if model is not None and (scenario_dir() / f"{model}_nominal.toml").is_file():
        return f"{model}_nominal"
    return "nominal"
