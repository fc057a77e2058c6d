"""SFE estimator core: aircraft models, identification, trim, reachability, PFD limits.

Pure numpy/scipy (numba for the level-set kernels); no web code, no global state. Modules are
ordered so that each imports only what is below it:

    atmosphere, aircraft            parameters as data, ISA air data
    vgamma                          the reduced V-gamma model of seed 000 eq. 9 (affine in c)
    trim, bank, polar               closed-form trim envelope (eq. 19, 32), max bank (eq. 29)
    scenario                        scenario files and the aircraft condition they imply

Importing it sets nothing process-wide: the numba / OpenMP settings of the level-set kernels are
applied by the entry points (`runtime_env.configure_process`).
"""
