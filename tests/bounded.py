"""Subprocesses that cannot hang a test run: each runs in its own process group with its output in
files (a pipe held open by a grandchild, e.g. a torchrun worker or a Ray raylet, blocks
`subprocess.run(capture_output=True, timeout=...)` forever even after the child is killed)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import tempfile
from collections.abc import Sequence


def run_bounded(cmd: Sequence[str], timeout: float, **kwargs) -> subprocess.CompletedProcess:
    """`cmd` run to completion within `timeout` seconds, with its stdout and stderr as text; on
    timeout its whole process group is killed and the test fails with the tail of its output."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, text=True, start_new_session=True, **kwargs)
        try:
            proc.wait(timeout=timeout)
            timed_out = False
        except subprocess.TimeoutExpired:
            timed_out = True
        finally:
            # Whatever of the group is left (daemons the command started), timed out or not.
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    if timed_out:
        raise AssertionError(f"{' '.join(map(str, cmd))} ran past {timeout} s; its stderr ends:\n{stderr[-3000:]}")
    return subprocess.CompletedProcess(list(cmd), proc.returncode, stdout, stderr)
