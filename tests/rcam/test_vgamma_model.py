"""The reduced model of seed 000 eq. 9 in its affine form f = f0 + G c."""

import numpy as np

from core.rcam.vgamma import dynamics, state_jacobian


def eq9_direct(m, V, gamma, T, alpha, phi, beta):
    """Eq. 9 written out term by term, independent of the affine split."""
    CD0, CDa, CDa2, CL0, CLa = m.c
    k = m.rho * m.S / (2 * m.mass)
    Vdot = -k * V**2 * CD0 - m.g * np.sin(gamma) + T / m.mass - k * V**2 * (CDa * alpha + CDa2 * alpha**2)
    gdot = -(m.g / V) * np.cos(gamma) + k * V * (CL0 + CLa * alpha) * np.cos(phi) - k * V * m.CYb * beta * np.sin(phi)
    return np.array([Vdot, gdot])


def test_affine_split_equals_eq9(nominal):
    rng = np.random.default_rng(1)
    V, gamma, T = rng.uniform(50, 150, 200), rng.uniform(-0.3, 0.3, 200), rng.uniform(2e4, 4e5, 200)
    alpha, phi, beta = rng.uniform(0, 0.25, 200), rng.uniform(-1, 1, 200), rng.uniform(-0.1, 0.1, 200)
    got = np.array([dynamics(nominal, V[i], gamma[i], T[i], alpha[i], phi[i], beta[i]) for i in range(200)]).T
    np.testing.assert_allclose(got, eq9_direct(nominal, V, gamma, T, alpha, phi, beta), rtol=1e-12, atol=1e-12)


def test_jacobian_matches_finite_differences(nominal):
    V, gamma, T, alpha, phi, beta = 70.0, 0.05, 2e5, 0.08, 0.4, 0.03
    J = np.array(state_jacobian(nominal, V, gamma, alpha, phi, beta)).reshape(2, 2)
    h = 1e-6
    fd = np.column_stack(
        [
            (
                dynamics(nominal, V + h, gamma, T, alpha, phi, beta)
                - dynamics(nominal, V - h, gamma, T, alpha, phi, beta)
            )
            / (2 * h),
            (
                dynamics(nominal, V, gamma + h, T, alpha, phi, beta)
                - dynamics(nominal, V, gamma - h, T, alpha, phi, beta)
            )
            / (2 * h),
        ]
    )
    np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-9)
