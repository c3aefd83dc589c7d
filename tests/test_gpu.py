"""The GPU test subset (``pytest -m gpu``): the same cases on the CPU and on cuda:0 agree.

Skipped where Warp sees no CUDA device (CI). On the GPU machine each case of
``benchmarks/gpu_check.py`` (the dam break in float64 and float32, still water,
the dam break with mirrored walls, and with the wide viscous kernel) runs on the CPU and on ``cuda:0``, on one
rank and on two ranks sharing the card, through ``tests/mpi_scripts/run_steps.py``;
the test asserts that every particle is there and that positions and steps
agree to round-off: the summation order of the atomics differs between the
two devices, so float64 results differ by about 1e-13 dx after 200 steps and
float32 ones by about 1e-7 dx (measured, ``benchmarks/results/gpu_check_*.md``).
The tolerances below are 1e3 times those figures.

Where this Warp has no CPU compiler (the GPU machine's device bundle), the CPU
results come from ``DISTSPH_GPU_REF=DIR``: the references that ``python
benchmarks/gpu_check.py DIR --make-ref`` wrote on a CPU machine (200 steps).
"""

import importlib.util
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from distsph.study import spec

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("gpu_check", ROOT / "benchmarks" / "gpu_check.py")
gpu_check = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(gpu_check)

STEPS = 200
REF_DIR = os.environ.get("DISTSPH_GPU_REF", "")
TOL_DX = {"float64": 1e-10, "float32": 1e-4}
TOL_DT = {"float64": 1e-15, "float32": 1e-8}


def _cuda_count() -> int:
    from distsph.runtime import init_warp

    return init_warp().get_cuda_device_count()


pytestmark = [pytest.mark.gpu, pytest.mark.skipif(_cuda_count() == 0, reason="no CUDA device")]


def _run(case: str, prec: str, out: Path, device: str, ranks: int) -> dict:
    launcher = [*spec.launcher(), "-n", str(ranks)] if ranks > 1 else []
    gpu_check.run([*launcher, sys.executable, str(gpu_check.SCRIPT), case, str(STEPS), prec, str(out)], device)
    return dict(np.load(out))


def _cpu_reference(case: str, prec: str, tmp_path: Path) -> dict:
    if REF_DIR:
        return dict(np.load(Path(REF_DIR) / f"cpu_{case}_{prec}.npz"))
    from distsph.runtime import init_warp

    if not init_warp().is_cpu_available():  # each CPU run would fail inside Warp's compiler call
        pytest.fail("this Warp has no CPU compiler (the GPU machine's device bundle): set DISTSPH_GPU_REF=DIR, "
                    "the CPU references that `python benchmarks/gpu_check.py DIR --make-ref` wrote on a CPU machine")
    return _run(case, prec, tmp_path / "cpu.npz", "cpu", 1)


@pytest.mark.parametrize("ranks", [1, 2])
@pytest.mark.parametrize("case,prec", gpu_check.CASES)
def test_cuda_matches_cpu(tmp_path, case, prec, ranks):
    ref = _cpu_reference(case, prec, tmp_path)
    r = gpu_check.compare(ref, _run(case, prec, tmp_path / "gpu.npz", "cuda:0", ranks))
    assert r["same_set"], f"{case} {prec} on {ranks} rank(s): particles lost or added on the GPU"
    assert r["max_dx"] < TOL_DX[prec], f"{case} {prec}: positions differ by {r['max_dx']:.3e} dx"
    assert r["max_ddt"] < TOL_DT[prec], f"{case} {prec}: steps differ by {r['max_ddt']:.3e} s"
