"""SFE estimator core: aircraft models, identification, trim, reachability, PFD limits.

Pure numpy/scipy (numba for the level-set kernels); no web code, no global state. Modules are
ordered so that each imports only what is below it:

    atmosphere, aircraft            parameters as data, ISA air data
    vgamma                          the reduced V-gamma model of seed 000 eq. 9 (affine in c)
    trim, bank, polar               closed-form trim envelope (eq. 19, 32), max bank (eq. 29)
    scenario                        scenario files and the aircraft condition they imply
"""
import os as _os
import sys as _sys

# numba's code generation: LLVM's tuning for AVX-512 CPUs prefers 256-bit vectors; the level-set
# stage kernels are compute-bound and run faster on 512-bit ones (V-gamma 101 x 101 pair, same
# process and machine: 78 -> 60-70 ms; a 3-D WENO5 stage 24-30 -> 17 ns per cell). numba reads it
# from the environment when it is imported (and child processes, e.g. Dask workers, inherit it)
# and uses it when it first compiles, so a numba imported before core still takes it; a value
# the user sets wins, and on a CPU without AVX-512 the flag changes nothing.
if "NUMBA_CPU_FEATURES" not in _os.environ:
    from llvmlite import binding as _llvm

    _os.environ["NUMBA_CPU_FEATURES"] = _llvm.get_host_cpu_features().flatten() + ",-prefer-256-bit"
    if "numba" in _sys.modules:
        _sys.modules["numba"].config.CPU_FEATURES = _os.environ["NUMBA_CPU_FEATURES"]
