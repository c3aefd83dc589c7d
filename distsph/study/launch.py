"""One point's child process: exit status, wall time, peak memory, timeout, environment."""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import subprocess
import threading
import time as wallclock
from dataclasses import dataclass
from pathlib import Path

from .spec import PACKAGE_ROOT

log = logging.getLogger(__name__)


@dataclass
class Launch:
    """What one child process did: exit status, wall time [s], peak RSS [KiB]."""

    exit_code: int
    wall_s: float
    maxrss_kib: int
    timed_out: bool = False


def launch(cmd: list[str], log_path: Path, timeout_s: float = 0.0, env: dict | None = None,
           append: bool = False) -> Launch:
    """Run ``cmd`` with stdout+stderr into ``log_path`` (after its text if ``append``) and wait for it.

    Peak memory is the largest ``VmHWM`` (the high-water resident set of one
    process's own address space, /proc/PID/status) of the child and its
    descendants (e.g. the ranks under mpiexec), sampled every 50 ms. Not
    ``ru_maxrss``: on Linux a child's ru_maxrss starts at the parent's
    resident set at fork (measured: a child running ``pass`` from a 500 MB
    parent reported 529 MB), so it would charge this process's memory to every
    point. ``timeout_s`` > 0 sends SIGTERM to the child's process group after that many seconds: soft, as a
    run in its loop ends after its step in progress (the first compiles the kernels) and its checkpoint.

    The child runs in its own session, so that a timeout can end it and its
    descendants together (under mpiexec, MPICH's hydra starts each rank in a
    session of its own and passes the SIGTERM it gets on to them: measured,
    both ranks checkpoint at one step, ``tests/test_study.py``). The own
    session also shields the child from signals sent to this process: a SIGTERM or SIGHUP to the study (``timeout``, a batch system's
    time limit, a closed terminal) is therefore turned into an exception here
    that ends the child's group and waits for it (the solver checkpoints on
    SIGTERM) before the study exits. Without it a study killed from outside
    left its current run going: a resumed study then ran the same point
    twice on one GPU, each at half the speed (the H100 study of 2026-12-14).
    """
    start = wallclock.perf_counter()
    with open(log_path, "a" if append else "w") as sink:
        proc = subprocess.Popen(cmd, stdout=sink, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    try:
        with _signals_raise():
            status, usage, timed_out = _wait(proc, start, timeout_s)
    except BaseException:
        _end_group(proc)
        raise
    proc.returncode = os.waitstatus_to_exitcode(status)
    return Launch(proc.returncode, wallclock.perf_counter() - start, int(usage), timed_out)


class Stopped(SystemExit):
    """SIGTERM or SIGHUP reached the study while a child ran (exit status 128 + signal)."""


@contextlib.contextmanager
def _signals_raise():
    """Within: SIGTERM and SIGHUP raise :class:`Stopped` (main thread only; elsewhere nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, _frame):
        raise Stopped(128 + signum)

    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _hwm_kib(pid: int) -> int:
    """Largest VmHWM [KiB] of ``pid`` and its descendants (0 where /proc has none)."""
    peak, todo = 0, [pid]
    while todo:
        p = todo.pop()
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmHWM:"):
                    peak = max(peak, int(line.split()[1]))
            for task in Path(f"/proc/{p}/task").iterdir():
                todo += [int(c) for c in (task / "children").read_text().split()]
        except (OSError, ValueError):
            continue
    return peak


def _wait(proc, start: float, timeout_s: float):
    """(wait status, peak VmHWM [KiB], timed out) of the child."""
    timed_out, peak = False, 0
    while True:
        peak = max(peak, _hwm_kib(proc.pid))
        pid, status, _ = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            return status, peak, timed_out
        if timeout_s > 0 and not timed_out and wallclock.perf_counter() - start > timeout_s:
            log.warning("pid %d: over %.0f s, ending it", proc.pid, timeout_s)
            _signal_group(proc, signal.SIGTERM)
            timed_out = True
        wallclock.sleep(0.05)


def _signal_group(proc, sig) -> None:
    try:
        os.killpg(proc.pid, sig)
    except ProcessLookupError:
        pass


def _end_group(proc) -> None:
    """Stop the child we started (its own process group) and reap it."""
    _signal_group(proc, signal.SIGTERM)
    try:
        os.wait4(proc.pid, 0)
    except ChildProcessError:
        pass


def child_env() -> dict:
    """The environment of a run: this one, with this package first on PYTHONPATH."""
    path = os.environ.get("PYTHONPATH", "")
    return dict(os.environ, PYTHONPATH=str(PACKAGE_ROOT) + (os.pathsep + path if path else ""))
