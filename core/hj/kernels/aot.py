"""Ahead-of-time compiled entry points of the generated kernel modules: a new process loads them in
well under a millisecond.

numba's on-disk cache (cache.py) spares a new process the compile, not the set-up: the first call of
any jitted function in a process builds numba's typing and target contexts (its registries of
every numpy and builtin overload, the runtime's helper functions) before it even looks at the
cache, 0.3-1 s on the 2-core machine, and then links the cached object code. numba's AOT compiler
(`numba.pycc.CC`) compiles the very same functions (the generated module's `march_<scheme>`, with
every stage and helper it calls inlined or linked in) into a CPython extension module that imports
without numba, so the first solve of a process costs what every other one does (`sfe envelope`'s
solve_s in a new process, the server worker's first exact envelope).

One extension per entry point and argument signature (the numba types of the actual arguments:
dtype, dimension, layout), built on first use and kept beside the generated modules under
kernel_dir()/aot. Its name carries the kernel module's name (which carries the hash of every input
of the generated source, cache.py) and the host CPU's model and features, since the code is built
for this CPU's vector units and a cache shared with another machine must not load it there.

The wrappers pycc generates hold the GIL during the call; the kernels of `solve_concurrently` run
side by side in threads, so the build asks for numba's `release_gil` flag (what `nogil=True` gives
the jitted versions) through the one place pycc creates its compile flags (`_NogilFlags`).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.util
import logging
import os
import shutil
import sys
import tempfile
import threading
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
from numba.core.errors import NumbaPendingDeprecationWarning

from core.hj.kernels.cache import kernel_dir

log = logging.getLogger(__name__)
_LOADED: dict[tuple[str, str, str], Callable] = {}
_LOADING = threading.Lock()


def host_tag() -> str:
    """Short hash of the host CPU's model and feature set (what the extension's code assumes)."""
    from llvmlite import binding

    cpu = binding.get_host_cpu_name() + binding.get_host_cpu_features().flatten()
    return hashlib.sha256(cpu.encode()).hexdigest()[:8]


_SCALARS = {bool: "b1", int: "i8", float: "f8"}


def type_text(value) -> str:
    """numba's signature text for one argument: 'f4[:, ::1]' for a C-contiguous 2-D float32 array.
    Spelled out here because `numba.typeof` would set up numba's typing context, the very cost
    this module avoids (module docstring)."""
    if isinstance(value, np.ndarray):
        code = f"{value.dtype.kind}{value.dtype.itemsize}"
        axes = [":"] * value.ndim
        if value.flags.c_contiguous and value.ndim:
            axes[-1] = "::1"
        return f"{code}[{', '.join(axes)}]"
    if isinstance(value, np.generic):
        return f"{value.dtype.kind}{value.dtype.itemsize}"
    return _SCALARS[type(value)]


def signature_of(args) -> str:
    """Signature text of a kernel call with these arguments (the kernels return their step count)."""
    return f"i8({', '.join(type_text(a) for a in args)})"


def extension_path(module_name: str, entry: str, signature: str) -> Path:
    sig = hashlib.sha256(f"{entry}{signature}".encode()).hexdigest()[:12]
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    # "__" after the kernel module's name: cache.prune_stale_kernels finds a version's extensions by it
    return kernel_dir() / "aot" / f"{module_name}__{entry}_{sig}_{host_tag()}{suffix}"


def compiled_entry(module_name: str, entry: str, args, kernels: Callable[[], ModuleType]) -> Callable:
    """`<entry>` of the generated kernel module `module_name` (cache.kernel_name) compiled ahead of
    time for the types of `args`: built once per machine from the module `kernels()` loads, then
    imported, so a process that finds the extension loads neither that module nor numba's dispatch."""
    signature = signature_of(args)
    key = (module_name, entry, signature)
    with _LOADING:
        if key not in _LOADED:
            path = extension_path(module_name, entry, signature)
            try:
                if not path.exists():
                    _build(kernels(), entry, signature, path)
                _LOADED[key] = getattr(_import_extension(path), entry)
            except Exception as err:  # no C compiler or linker here, a read-only cache, ...
                # numba's JIT of the same function computes the same values; only the set-up
                # cost of a new process comes back
                log.warning("ahead-of-time kernel %s.%s unavailable (%s); using numba's JIT", module_name, entry, err)
                _LOADED[key] = getattr(kernels(), entry)
    return _LOADED[key]


def _import_extension(path: Path) -> ModuleType:
    name = path.name.split(".")[0]
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load the compiled kernel extension {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    sys.modules[name] = module
    return module


def _build(module: ModuleType, entry: str, signature: str, path: Path) -> None:
    """Compile `module.<entry>` for `signature` into the extension at `path` (atomically: a
    concurrent process never imports half a file)."""
    with warnings.catch_warnings():
        # pending deprecation since numba 0.57 with no replacement yet; this is the only AOT route
        warnings.simplefilter("ignore", category=NumbaPendingDeprecationWarning)
        from numba.pycc import CC

    path.parent.mkdir(parents=True, exist_ok=True)
    name = path.name.split(".")[0]
    with tempfile.TemporaryDirectory(dir=path.parent, prefix=f".{name}.") as build, _releasing_gil():
        cc = CC(name)
        cc.output_dir = build
        cc.target_cpu = "host"
        cc.verbose = False
        cc.export(entry, signature)(getattr(module, entry).py_func)
        cc.compile()
        (built,) = Path(build).glob(f"{name}*")
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}")
        shutil.move(str(built), tmp)
        os.replace(tmp, path)


@contextlib.contextmanager
def _releasing_gil() -> Iterator[None]:
    """pycc compiles every export with a fresh `Flags()` of numba.pycc.compiler; for the duration
    of a build that name is a subclass that also sets `release_gil` (module docstring)."""
    from numba.core.compiler import Flags

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=NumbaPendingDeprecationWarning)
        from numba.pycc import compiler

    class _NogilFlags(Flags):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.release_gil = True  # type: ignore[assignment]  # an Option descriptor: set by value

    saved = compiler.Flags
    setattr(compiler, "Flags", _NogilFlags)  # noqa: B010 (a module attribute mypy takes for a type)
    try:
        yield
    finally:
        setattr(compiler, "Flags", saved)  # noqa: B010
