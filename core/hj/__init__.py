"""Generic Hamilton-Jacobi level-set reachability (knows nothing about aircraft).

grid             Cartesian node grid, interpolation
derivatives      ENO2 / WENO5 upwind one-sided derivatives
sets             implicit target functions (signed distances, largest inscribed rectangle)
solver           Lax-Friedrichs + TVD-RK reachable tubes: Hamiltonian, SolverSettings, solve
numpy_reference  the same scheme in plain numpy (backend="numpy"), baseline and cross-check
kernels          the fused numba kernels: source templates, on-disk cache of the generated modules
band             narrow band: which cells a step updates, band-limited time step
examples         model problems with exact answers (advection, growing/shrinking disk, double integrator)
"""

from core.hj.grid import Grid
from core.hj.solver import Hamiltonian, ReachTube, SolverSettings, solve

__all__ = ["Grid", "Hamiltonian", "ReachTube", "SolverSettings", "solve"]
