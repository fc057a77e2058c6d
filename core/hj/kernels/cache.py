"""Generated kernel modules on disk: where they live, their names, pruning and loading.

A jitted function passed as an argument or captured in a closure defeats numba's on-disk cache
(the dispatcher's type carries a per-process id), so the kernel for a given Hamiltonian is a small
module file (templates.py) that imports that Hamiltonian by name and is compiled with `cache=True`.
The file embeds a hash of the Hamiltonian's module, the derivative and band modules and the
templates: numba's cache checks only the timestamp of the file it compiled, so an edit of any of
them must rewrite the file for numba to recompile. Otherwise a new process loads machine code from
the cache and never waits for a compile.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import inspect
import os
import re
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

from core.hj import band, derivatives
from core.hj.kernels import templates

STALE_KERNEL_AGE_S = 7 * 24 * 3600


def kernel_dir() -> Path:
    """Where generated kernel modules and numba's cache of them live (env SFE_KERNEL_DIR)."""
    return Path(os.environ.get("SFE_KERNEL_DIR", Path.home() / ".cache" / "sfe" / "hj_kernels"))


def prune_stale_kernels(directory: Path, prefix: str, keep: str, max_age_s: float = STALE_KERNEL_AGE_S) -> list[str]:
    """Delete the other versions of one kernel (same Hamiltonian, dimension and threading, another
    source hash, or the unhashed name of older releases) unused for `max_age_s`, with numba's
    cache files and the ahead-of-time extensions (aot.py) of them; returns the module names removed. Every edit of the numerics writes a new
    version, so without this the directory only grows. A version loaded within the age limit is
    kept: another checkout sharing the directory may use it."""
    pattern = re.compile(re.escape(prefix) + r"(_[0-9a-f]{12})?\.py")
    removed = []
    now = time.time()
    for path in directory.glob(f"{prefix}*.py"):
        if path.stem == keep or not pattern.fullmatch(path.name):
            continue
        try:
            if now - path.stat().st_mtime < max_age_s:
                continue
            for cached in [
                *(directory / "__pycache__").glob(f"{path.stem}.*"),
                *(directory / "aot").glob(f"{path.stem}__*"),
            ]:
                cached.unlink(missing_ok=True)
            path.unlink(missing_ok=True)
        except OSError:  # a concurrent prune or a read-only directory: nothing to undo
            continue
        removed.append(path.stem)
    return removed


_LOADED: dict[tuple[str, str, int, bool], ModuleType] = {}
_NAMES: dict[tuple[str, str, int, bool], str] = {}
_LOADING = threading.Lock()  # threads of solve_concurrently may ask for the same kernel at once


def compiled_kernels(value: Callable, ndim: int, parallel: bool = True) -> ModuleType:
    """The generated kernel module for a jitted scalar Hamiltonian (written and imported once).

    parallel=True splits every stage over the rows of axis 0 (numba prange, all cores);
    parallel=False gives a single-threaded kernel that releases the GIL, for running independent
    solves side by side in threads (`solve_concurrently`)."""
    py = getattr(value, "py_func", value)
    key = (py.__module__, py.__qualname__, ndim, parallel)
    with _LOADING:
        if key not in _LOADED:
            _LOADED[key] = _load_kernels(py, ndim, parallel)
    return _LOADED[key]


def kernel_name(value: Callable, ndim: int, parallel: bool) -> str:
    """Name of the generated kernel module `compiled_kernels` loads, without loading it: what the
    ahead-of-time extensions (aot.py) are named after. Importing the module (its source compiled
    by Python, a numba dispatcher per function) costs a new process 6-8 ms; the extension does not
    need it. The name's hash is computed once per process, and the module's file, where it exists,
    is marked as in use (`prune_stale_kernels`)."""
    py = _importable(value)
    key = (py.__module__, py.__qualname__, ndim, parallel)
    with _LOADING:
        if key not in _NAMES:
            _NAMES[key] = _module_name(py, ndim, parallel, kernel_source_of(py, ndim, parallel))
            with contextlib.suppress(OSError):  # not written yet, or a read-only directory
                os.utime(kernel_dir() / f"{_NAMES[key]}.py")
    return _NAMES[key]


def kernel_source_of(py: Callable, ndim: int, parallel: bool) -> str:
    """Generated source for `py`, ending in the hash of every input it depends on (module docstring)."""
    digest = hashlib.sha256()
    for path in (inspect.getsourcefile(py), derivatives.__file__, band.__file__, templates.__file__):
        digest.update(Path(str(path)).read_bytes())
    return (
        templates.kernel_source(py.__module__, py.__qualname__, ndim, parallel, templates.value_extras(py, ndim))
        + f"# inputs sha256 {digest.hexdigest()}\n"
    )


def _importable(value: Callable) -> Callable:
    """The Python function of a jitted one, which the generated module must be able to import."""
    py = getattr(value, "py_func", value)
    if "<locals>" in py.__qualname__ or py.__module__ == "__main__":
        raise ValueError("Hamiltonian.value must be a module-level function of an importable module")
    return py


def _prefix(py: Callable, ndim: int, parallel: bool) -> str:
    return f"sfe_hj_{py.__module__.replace('.', '_')}_{py.__qualname__}_{ndim}d_{'par' if parallel else 'ser'}"


def _module_name(py: Callable, ndim: int, parallel: bool, source: str) -> str:
    # the source's hash in the name: checkouts of different versions sharing the kernel directory
    # never replace each other's module (and force numba to recompile) while one is running
    return f"{_prefix(py, ndim, parallel)}_{hashlib.sha256(source.encode()).hexdigest()[:12]}"


def _load_kernels(py: Callable, ndim: int, parallel: bool) -> ModuleType:
    _importable(py)
    source = kernel_source_of(py, ndim, parallel)
    name = _module_name(py, ndim, parallel, source)
    path = kernel_dir() / f"{name}.py"
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists():  # the name carries the source's hash: an existing file is this source
        tmp = path.with_suffix(f".{os.getpid()}.{threading.get_ident()}.tmp")
        tmp.write_text(source)
        os.replace(tmp, path)  # atomic: a concurrent process never imports half a file
    os.utime(path)  # last use, for `prune_stale_kernels` in other checkouts
    prune_stale_kernels(path.parent, _prefix(py, ndim, parallel), keep=name)
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load the generated kernel module {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
