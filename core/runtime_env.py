"""Process-wide numba / OpenMP settings for the level-set kernels, applied by the entry points.

`configure_process()` is the first thing `sfe` (server/cli.py), the bench/ scripts and the test
suite (tests/conftest.py) do; importing `core` changes nothing in the environment. Both settings
are environment variables, so the processes started afterwards (the exact-solve worker of
server/runtime.py, the Dask workers of core/envdb) inherit them. A value the user has set wins.
"""

from __future__ import annotations

import os
import sys


def configure_process() -> None:
    """Set the numba code-generation and OpenMP defaults (below) unless already set."""
    prefer_512_bit_vectors()
    # numba's OpenMP pool otherwise spins while it waits at the end of every parallel stage: on a
    # machine shared with other busy processes the spinning threads take their cores, and a stage
    # waits for whichever thread was descheduled. libgomp reads this when numba starts its pool,
    # i.e. at the first parallel solve.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def prefer_512_bit_vectors() -> None:
    """LLVM's tuning for AVX-512 CPUs prefers 256-bit vectors; the level-set stage kernels are
    compute-bound and run faster on 512-bit ones. numba reads NUMBA_CPU_FEATURES when it is
    imported and uses it when it first compiles, so a numba imported before this call still takes
    it; on a CPU without AVX-512 the flag changes nothing."""
    if "NUMBA_CPU_FEATURES" in os.environ:
        return
    from llvmlite import binding

    os.environ["NUMBA_CPU_FEATURES"] = binding.get_host_cpu_features().flatten() + ",-prefer-256-bit"
    if "numba" in sys.modules:
        sys.modules["numba"].config.CPU_FEATURES = os.environ["NUMBA_CPU_FEATURES"]
