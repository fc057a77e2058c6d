import numpy as np
import pytest

from core.aircraft import load_rcam
from core.condition import AircraftCondition
from core.vgamma import vgamma_model


@pytest.fixture(scope="session", autouse=True)
def compiled_envelope_kernels():
    """Compile (or load) the V-gamma kernels once, before any test times a solve: a first compile
    on a fresh machine takes ~30 s per kernel (`sfe serve` does the same at start, `warm_up`)."""
    from core.envelope import warm_up
    warm_up()


@pytest.fixture(scope="session")
def rcam():
    return load_rcam()


@pytest.fixture(scope="session")
def nominal(rcam):
    return vgamma_model(rcam)


@pytest.fixture(scope="session")
def iced(rcam):
    """Seed 000 Sec. 4.1.1: lift x0.8, drag x1.2."""
    return vgamma_model(rcam, AircraftCondition(lift_scale=0.8, drag_scale=1.2))


@pytest.fixture(scope="session")
def iced_stall(rcam):
    return vgamma_model(rcam, AircraftCondition(lift_scale=0.8, drag_scale=1.2, alpha_max_rad=np.radians(8.0)))
