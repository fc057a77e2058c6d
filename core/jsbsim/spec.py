"""`--truth` specs: 'rcam' (the RCAM 6-DOF, core/rcam/truth) or 'jsbsim:NAME' (JSBSim's aircraft NAME,
core/jsbsim/truth.py), the aircraft file that describes each and its nominal scenario. Imports
nothing heavy: the commands' parsers and the server's configuration use it."""

from __future__ import annotations

TRUTH_PREFIX = "jsbsim:"


def truth_model(spec: str) -> str | None:
    """The JSBSim model of a `--truth` spec ('jsbsim:737' -> '737'), None for 'rcam'."""
    if spec == "rcam":
        return None
    if spec.startswith(TRUTH_PREFIX) and len(spec) > len(TRUTH_PREFIX):
        return spec[len(TRUTH_PREFIX) :]
    raise ValueError(f"--truth {spec!r}: allowed are 'rcam' and 'jsbsim:NAME' (a JSBSim aircraft)")


def truth_aircraft(spec: str) -> str:
    """The aircraft file that describes a truth: 'rcam', or the JSBSim model's name."""
    return truth_model(spec) or "rcam"


def nominal_scenario(spec: str) -> str:
    """The scenario a truth starts and resets to: `nominal` (the RCAM's, at 75 m/s), or the JSBSim
    aircraft's own `NAME_nominal` where one is shipped (a 737 cannot fly the RCAM's approach speed
    clean); else `nominal` too, which fails with the trim's message if the aircraft cannot fly it."""
    from core.scenario import scenario_dir

    model = truth_model(spec)
    if model is not None and (scenario_dir() / f"{model}_nominal.toml").is_file():
        return f"{model}_nominal"
    return "nominal"
