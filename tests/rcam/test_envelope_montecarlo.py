"""Monte Carlo check of the 5 s tubes on the non-simplified point-mass model (L11, issue 3).

Inside: >= 500 states at least one cell inside the tube (and off the domain edge, where the
computed set is cut by the domain) fly the minimum-time value-gradient feedback on the full model
(core.rcam.hamiltonian.full_dynamics: thrust along the body axis, no small-angle terms) and must reach
the target rectangle within 5 s in >= 99 %. Forward sets are checked on the time-reversed flow.

Outside: >= 500 states at least one cell outside, each flying 4 constant bang-bang corners, 8
random bang-bang and 8 random interior input histories (switching every 0.5 s) and the feedback
itself. Under the reduced model of eq. 9 (the solver's model) none may reach the target. Under the
full model the thrust component T sin(alpha) adds up to 9 % of the weight in lift, which eq. 9
drops; the paper reports that its simplifications hold (L11). Measured here: a few states within
about one cell of the backward-set edge do reach on the full model; from two cells out none does.
"""

import numpy as np
import pytest
from scipy import ndimage

from core.rcam.envelope import maneuvering_envelope
from core.rcam.hamiltonian import min_time_feedback, simulate_to_target
from core.rcam.parameters import load_rcam
from core.rcam.vgamma import vgamma_model
from core.scenario import condition_at, load_scenario

N_STATES, N_RANDOM = 500, 16
FULL_MODEL_REACH_FROM_ONE_CELL = {
    ("nominal", "backward"): 1,
    ("nominal", "forward"): 0,
    ("icing_stall", "backward"): 0,
    ("icing_stall", "forward"): 0,
}
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module", params=["nominal", "icing_stall"])
def case(request):
    model = vgamma_model(load_rcam(), condition_at(load_scenario(request.param)))
    return request.param, model, maneuvering_envelope(model)


def _sample(env, mask, n, rng):
    """n states uniform in the cells of the nodes of `mask`."""
    idx = np.argwhere(mask)
    pick = idx[rng.integers(0, len(idx), n)]
    dg, dv = env.grid.spacing
    gamma = np.clip(env.gamma[pick[:, 0]] + rng.uniform(-0.5, 0.5, n) * dg, env.gamma[0], env.gamma[-1])
    V = np.clip(env.V[pick[:, 1]] + rng.uniform(-0.5, 0.5, n) * dv, env.V[0], env.V[-1])
    return gamma, V


def _off_domain_edge(mask, cells):
    return ndimage.binary_erosion(np.ones_like(mask), np.ones((2 * cells + 1,) * 2), border_value=0)


def _tube(env, direction):
    return (env.backward_tube, env.backward, 1.0) if direction == "backward" else (env.forward_tube, env.forward, -1.0)


@pytest.mark.parametrize("direction", ["backward", "forward"])
def test_L11_feedback_reaches_target_from_inside(case, direction):
    name, model, env = case
    tube, mask, sign = _tube(env, direction)
    inner = ndimage.binary_erosion(mask, np.ones((3, 3)), border_value=0) & ~env.target
    gamma, V = _sample(env, inner, N_STATES, np.random.default_rng(11))
    hit = simulate_to_target(
        model,
        env.target_box,
        gamma,
        V,
        lambda t, g, v: min_time_feedback(tube, model, g, v, time_sign=sign),
        time_sign=sign,
    )
    print(f"{name} {direction}: {100 * hit.mean():.1f} % of {N_STATES} inside states reach the target in 5 s")
    assert hit.mean() >= 0.99


def _any_input_reaches(model, env, tube, sign, gamma, V, rng, small_angle):
    """Per state: does any of the sampled input histories reach the target within 5 s?"""
    per = 4 + N_RANDOM + 1
    g, v = np.repeat(gamma, per), np.repeat(V, per)
    kind = np.tile(np.arange(per), gamma.size)  # 0-3 corners, 4..4+N_RANDOM-1 random, last feedback
    corner_T = np.array([model.T_min, model.T_max, model.T_min, model.T_max])
    corner_a = np.array([model.alpha_min, model.alpha_min, model.alpha_max, model.alpha_max])
    bang = kind < 4 + N_RANDOM // 2
    u_T, u_a = rng.uniform(size=(2, 11, g.size))
    feedback = kind == per - 1

    def controller(t, gg, vv):
        j = min(int(t / 0.5), 10)
        T = np.where(
            bang, np.where(u_T[j] < 0.5, model.T_min, model.T_max), model.T_min + u_T[j] * (model.T_max - model.T_min)
        )
        a = np.where(
            bang,
            np.where(u_a[j] < 0.5, model.alpha_min, model.alpha_max),
            model.alpha_min + u_a[j] * (model.alpha_max - model.alpha_min),
        )
        corner = kind < 4
        T[corner], a[corner] = corner_T[kind[corner]], corner_a[kind[corner]]
        T[feedback], a[feedback] = min_time_feedback(tube, model, gg[feedback], vv[feedback], time_sign=sign)
        return T, a

    hit = simulate_to_target(model, env.target_box, g, v, controller, time_sign=sign, small_angle=small_angle)
    return hit.reshape(gamma.size, per).any(axis=1)


@pytest.mark.parametrize("direction", ["backward", "forward"])
def test_L11_no_input_reaches_target_from_outside(case, direction):
    name, model, env = case
    tube, mask, sign = _tube(env, direction)
    rng = np.random.default_rng(12)
    outside = {
        cells: ~ndimage.binary_dilation(mask, np.ones((2 * cells + 1,) * 2)) & _off_domain_edge(mask, cells)
        for cells in (1, 2)
    }
    g1, v1 = _sample(env, outside[1], N_STATES, rng)
    reduced = _any_input_reaches(model, env, tube, sign, g1, v1, rng, small_angle=True)
    full = _any_input_reaches(model, env, tube, sign, g1, v1, rng, small_angle=False)
    g2, v2 = _sample(env, outside[2], N_STATES, rng)
    full_2 = _any_input_reaches(model, env, tube, sign, g2, v2, rng, small_angle=False)
    print(
        f"{name} {direction}: from >= 1 cell outside {100 * reduced.mean():.1f} % reach on the eq. 9 model, "
        f"{100 * full.mean():.1f} % on the full model; from >= 2 cells outside {100 * full_2.mean():.1f} % (full)"
    )
    assert not reduced.any()
    assert not full_2.any()
    # README (L11): the full model's extra T sin(alpha) lift lets 1 of the 500 states one cell outside
    # the nominal backward set reach; none elsewhere
    assert int(full.sum()) == FULL_MODEL_REACH_FROM_ONE_CELL[name, direction]
