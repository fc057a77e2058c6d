"""The value database built in the background while the server runs (process control)."""
from __future__ import annotations

import logging
import os
import subprocess
import sys
from pathlib import Path

log = logging.getLogger("sfe.runtime")


class DatabaseBuild:
    """`sfe db build --out PATH` in a low-priority child process; its progress goes to the server log.

    A separate process (not the exact-solve worker) so that the display keeps its exact re-solves
    while the database is built; niceness 10 so that the frame loop keeps its cadence."""

    def __init__(self, path):
        self.path = Path(path)
        log.info("building the value database at %s in the background (progress below)", self.path)
        self.proc = subprocess.Popen([sys.executable, "-m", "server.cli", "db", "build", "--out", str(self.path)],
                                     stdout=subprocess.DEVNULL, stderr=None, preexec_fn=lambda: os.nice(10))

    def finished(self) -> bool:
        return self.proc.poll() is not None

    def result(self):
        from core.rcam.database import ValueDatabase
        if self.proc.returncode != 0:
            log.error("background database build failed (exit %s); exact solves only", self.proc.returncode)
            return None
        return ValueDatabase.load(self.path)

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
