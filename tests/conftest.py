"""Shared test set-up: one Warp init, a case builder, the right mpiexec."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@pytest.fixture(scope="session")
def wp():
    from distsph.runtime import init_warp

    return init_warp()


def mpiexec() -> str:
    """The launcher next to sys.executable (never whatever is first on PATH)."""
    exe = Path(sys.executable).parent / "mpiexec"
    if not exe.exists():
        pytest.skip(f"no mpiexec next to {sys.executable}")
    return str(exe)


def run_mpi(n: int, *args, timeout=600) -> subprocess.CompletedProcess:
    """Run ``python ARGS`` (a script, or -m module) on n ranks; fail with its output if it fails."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cmd = [mpiexec(), "-n", str(n), sys.executable, *map(str, args)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    if proc.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return proc
