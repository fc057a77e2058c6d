"""The value database built in the background while the server runs (process control)."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

log = logging.getLogger("sfe.runtime")


def _background_priority() -> None:
    """In the child before exec: niceness 19 and one core (the last), so that its two solve threads
    (core.hj.solver.solve_concurrently) share that core and the display keeps the rest. With
    niceness 10 and both cores the stream fell to 10-19 Hz during the build on a 2-core machine."""
    os.nice(19)
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) > 1:
        os.sched_setaffinity(0, {cores[-1]})


def _read_value_database(path: Path):
    from core.rcam.database import ValueDatabase

    return ValueDatabase.load(path)


class DatabaseBuild:
    """`sfe db build --out PATH` (or `command`) in a low-priority child process; its progress goes
    to the server log; `reader(path)` opens what it built (default: the RCAM's value database).

    A separate process (not the exact-solve worker) so that the display keeps its exact re-solves
    while the database is built; `_background_priority` so that the frame loop keeps its cadence."""

    _reader: threading.Thread | None = None  # reads the finished build's file (`finished`)
    _outcome: object = None  # the database read, or the error reading it raised

    def __init__(self, path, command: list[str] | None = None, read: Callable[[Path], object] = _read_value_database):
        self.path = Path(path)
        self.started = time.monotonic()
        self._read_database = read
        log.info(
            "building the database at %s in the background at low priority on one core (minutes; progress below)",
            self.path,
        )
        env = {**os.environ, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        self.proc = subprocess.Popen(
            command or [sys.executable, "-m", "server.cli", "db", "build", "--out", str(self.path)],
            stdout=subprocess.DEVNULL,
            stderr=None,
            env=env,
            preexec_fn=_background_priority,
        )

    def finished(self) -> bool:
        """Whether the child has exited and its file has been read. The file (~120 MB for the
        product lattice) is read on a thread of its own: read in the frame loop it held the loop
        for the better part of a second (the stream fell to 14 Hz over 2 s as the build ended)."""
        if self.proc.poll() is None:
            return False
        if self._reader is None:
            self._reader = threading.Thread(target=self._read, name="sfe-database-read", daemon=True)
            self._reader.start()
        return not self._reader.is_alive()

    def _read(self) -> None:
        try:
            self._outcome = None if self.proc.returncode != 0 else self._read_database(self.path)
        except (OSError, ValueError) as err:
            self._outcome = err

    def result(self):
        """The database read once `finished()`; None after a failed build; raises what reading it raised."""
        if isinstance(self._outcome, Exception):
            raise self._outcome
        if self._outcome is None:
            log.error("background database build failed (exit %s); exact solves only", self.proc.returncode)
        return self._outcome

    def cancel(self, timeout_s: float = 2.0) -> None:
        """End the build and reap it (a terminated child left unwaited stays a zombie; one that
        ignores SIGTERM is killed)."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
