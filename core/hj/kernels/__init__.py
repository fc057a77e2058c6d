"""Fused numba kernels of the level-set solver, generated per Hamiltonian.

templates  source of the generated kernel module (Runge-Kutta stages, time loop, band rebuild)
cache      kernel directory, names by source hash, pruning of stale versions, loading
aot        the serial time loops compiled ahead of time (numba.pycc): loaded without numba's set-up
"""

from core.hj.kernels.cache import STALE_KERNEL_AGE_S, compiled_kernels, kernel_dir, prune_stale_kernels

__all__ = ["STALE_KERNEL_AGE_S", "compiled_kernels", "kernel_dir", "prune_stale_kernels"]
