"""Cessna Citation II with vertical-tail tip loss (seed 001, Nabi et al. JGCD 2018).

params (data file -> dataclasses), damage (eq. 10-14 mass properties), vertical_tail and
tailplane (component build-up of the tail's aerodynamic terms), derivatives (damaged eq. 15-17
coefficient set), aero (coefficients of eq. 15-17), model (the damaged aircraft at a Mach and
altitude), dynamics (eq. 18, 22-25, 28-30), box_lsq (batched bounded least squares), trim
(longitudinal and lateral trim sets, eq. 19-21, 26-27), reach (forward and backward reachable sets
of the reduced motions).

The envelope database: cases (the paper's lattice of cases and the function that solves one, run
by the generic builder core/envdb/build.py) and database (the store's default path and the
interpolating reader of core/envdb/interpolate.py with the paper's corner of the lattice).
"""
