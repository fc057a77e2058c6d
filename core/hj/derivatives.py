"""Upwind one-sided derivative approximations for Hamilton-Jacobi equations.

Osher & Fedkiw, *Level Set Methods and Dynamic Implicit Surfaces* (2003): ENO2 (Sec. 3.3) and
Jiang-Peng WENO5 (Sec. 3.4, eqs. 3.28-3.39) with the fixed epsilon of hj_reachability
(`WENO_EPS = 1e-6`, literature 6.1). Each function returns the left-biased derivative p- and the
right-biased p+ at the middle node from the values on a stencil along one axis.

The functions use only arithmetic, so one source serves two callers: numba inlines the compiled
scalar version (`weno5_nb`, `eno2_nb`) into the fused stage kernel (`kernels/templates.py`), and the
plain-numpy baseline calls `weno5`, `eno2` on whole shifted arrays. There is no second copy of the
scheme to drift apart.
"""

from __future__ import annotations

import numba as nb

WENO_EPS = 1e-6
GHOST_LAYERS = 3  # WENO5 needs three nodes on each side of the one being updated
SCHEMES = {"eno2": 2, "weno5": 5}


def weno5(um3, um2, um1, u0, up1, up2, up3, inv_dx, T):
    """(p-, p+) at u0 from the seven values u0-3 .. u0+3 (scalars or equally shaped arrays).

    T is the floating type of the values (np.float32 or np.float64): every constant is made a T,
    since numba widens a float32 operation with a float64 literal to float64 (with them typed a
    float32 stage runs 16 lanes per AVX-512 vector instead of 8)."""

    def one_sided(v1, v2, v3, v4, v5):
        # the five divided differences ordered along the upwind direction (O&F eqs. 3.28-3.35).
        # Squares are written as products: numba lowers `x ** 2` to a loop, which stops LLVM
        # from vectorising the kernel. The stencil weights are multiplied, not divided by: the
        # stage kernels do not let LLVM turn x / 6 into x * (1 / 6) (no approximate reciprocals,
        # kernels/templates.py FASTMATH), so each would stay a division, the costliest operation of
        # the stage.
        phi1 = v1 * T(1.0 / 3.0) - v2 * T(7.0 / 6.0) + v3 * T(11.0 / 6.0)
        phi2 = -v2 * T(1.0 / 6.0) + v3 * T(5.0 / 6.0) + v4 * T(1.0 / 3.0)
        phi3 = v3 * T(1.0 / 3.0) + v4 * T(5.0 / 6.0) - v5 * T(1.0 / 6.0)
        r1, t1 = v1 - T(2) * v2 + v3, v1 - T(4) * v2 + T(3) * v3
        r2, t2 = v2 - T(2) * v3 + v4, v2 - v4
        r3, t3 = v3 - T(2) * v4 + v5, T(3) * v3 - T(4) * v4 + v5
        s1 = T(13.0 / 12.0) * r1 * r1 + T(0.25) * t1 * t1 + T(WENO_EPS)
        s2 = T(13.0 / 12.0) * r2 * r2 + T(0.25) * t2 * t2 + T(WENO_EPS)
        s3 = T(13.0 / 12.0) * r3 * r3 + T(0.25) * t3 * t3 + T(WENO_EPS)
        # weights a_k = d_k / s_k^2 normalised by their sum; multiplied through by s1^2 s2^2 s3^2
        # that is one division instead of four (divisions dominate the cost of the fused stage)
        t1, t2, t3 = s1 * s1, s2 * s2, s3 * s3
        a1 = T(0.1) * t2 * t3
        a2 = T(0.6) * t1 * t3
        a3 = T(0.3) * t1 * t2
        return (a1 * phi1 + a2 * phi2 + a3 * phi3) / (a1 + a2 + a3)

    d0 = (um2 - um3) * inv_dx  # divided differences D_{i-3} .. D_{i+2}
    d1 = (um1 - um2) * inv_dx
    d2 = (u0 - um1) * inv_dx
    d3 = (up1 - u0) * inv_dx
    d4 = (up2 - up1) * inv_dx
    d5 = (up3 - up2) * inv_dx
    return one_sided(d0, d1, d2, d3, d4), one_sided(d5, d4, d3, d2, d1)


def eno2(um2, um1, u0, up1, up2, inv_dx, T):
    """(p-, p+) at u0 from the five values u0-2 .. u0+2 (second-order ENO, O&F Sec. 3.3); T as
    in `weno5`."""

    def smaller_magnitude(a, b):
        keep_a = T(abs(a) <= abs(b))
        return keep_a * a + (T(1) - keep_a) * b

    c_m = um2 - T(2) * um1 + u0
    c_0 = um1 - T(2) * u0 + up1
    c_p = u0 - T(2) * up1 + up2
    minus = (u0 - um1) * inv_dx + T(0.5) * inv_dx * smaller_magnitude(c_m, c_0)
    plus = (up1 - u0) * inv_dx - T(0.5) * inv_dx * smaller_magnitude(c_p, c_0)
    return minus, plus


# Compiled twins of the same source, inlined into the fused kernels.
weno5_nb = nb.njit(inline="always", fastmath=True, cache=True, error_model="numpy")(weno5)
eno2_nb = nb.njit(inline="always", fastmath=True, cache=True, error_model="numpy")(eno2)
