"""The communicator, global reductions and the device of each rank.

MPI is initialised here, when a ``Distributor`` is made, never on import of
the package. A one-rank run uses the same object with a size-1 communicator.
Reductions treat a rank that owns nothing correctly (``min`` of nothing is
+inf, ``sum`` of nothing is 0), in the spirit of Dedalus' ``global_min``.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import os
import sys

import numpy as np

log = logging.getLogger(__name__)


class Distributor:
    """Wraps an mpi4py communicator (COMM_WORLD by default)."""

    def __init__(self, comm=None):
        if comm is None:
            from mpi4py import MPI

            comm = MPI.COMM_WORLD
        self.comm = comm
        self.rank = comm.Get_rank()
        self.size = comm.Get_size()
        self.device_warning: str | None = None  # set by choose_device

    # Reductions ---------------------------------------------------------------
    def min(self, value: float) -> float:
        from mpi4py import MPI

        return float(self.comm.allreduce(float(value), op=MPI.MIN))

    def max(self, value: float) -> float:
        from mpi4py import MPI

        return float(self.comm.allreduce(float(value), op=MPI.MAX))

    def sum(self, values: np.ndarray) -> np.ndarray:
        """Element-wise global sum of a float64 array."""
        from mpi4py import MPI

        send = np.ascontiguousarray(values, dtype=np.float64)
        recv = np.empty_like(send)
        self.comm.Allreduce(send, recv, op=MPI.SUM)
        return recv

    def max_to_root(self, values: np.ndarray) -> np.ndarray | None:
        """Element-wise maximum on rank 0 (None elsewhere)."""
        from mpi4py import MPI

        send = np.ascontiguousarray(values, dtype=np.float64)
        recv = np.empty_like(send) if self.rank == 0 else None
        self.comm.Reduce(send, recv, op=MPI.MAX, root=0)
        return recv

    def allgather(self, obj):
        return self.comm.allgather(obj)

    def bcast(self, obj):
        return self.comm.bcast(obj, root=0)

    def barrier(self) -> None:
        self.comm.Barrier()

    @contextlib.contextmanager
    def abort_on_error(self, collective: tuple[type[BaseException], ...] = ()):
        """Run a block in which an error on one rank of several ends the whole job.

        An exception that only some ranks raise (a short halo message, a fault
        in one rank's data) would leave the others waiting in their next
        collective until the job's wall limit. Here the raising rank logs it
        with its traceback and calls MPI_Abort (exit status 1 for the job).
        Exceptions of the ``collective`` types, which every rank raises
        together (a lost particle: the health counters are summed), pass
        through, as does every exception of a one-rank run.
        """
        try:
            yield
        except collective:
            raise
        except Exception as exc:
            if self.size == 1:
                raise
            try:
                log.critical("rank %d of %d: %s: %s; aborting the job (MPI_Abort)", self.rank, self.size,
                             type(exc).__name__, exc, exc_info=True)
                for h in logging.getLogger("distsph").handlers:
                    h.flush()
                sys.stdout.flush()
                sys.stderr.flush()
            finally:  # a failing flush (a full disk) must not stop the abort
                self.comm.Abort(1)
                os._exit(1)  # MPICH's MPI_Abort can return before the launcher kills this rank: run nothing more

    # Devices ------------------------------------------------------------------
    def local_rank_and_size(self) -> tuple[int, int]:
        """This process's rank among the processes of its node, and their number (shared-memory split)."""
        from mpi4py import MPI

        node = self.comm.Split_type(MPI.COMM_TYPE_SHARED, key=self.rank)
        local, size = node.Get_rank(), node.Get_size()
        node.Free()
        return local, size

    def choose_device(self, request: str, *, announce: bool = True) -> str:
        """``cpu`` forces the CPU; ``auto``/``cuda`` map the local rank onto this node's GPUs.

        More ranks on a node than GPUs share cards round-robin, which works but time-slices
        each card: the node's first rank warns (``shared_gpu_warning``), now or, with
        ``announce=False``, when the caller logs ``self.device_warning`` (e.g. once the
        run's log file is open).
        """
        import warp as wp

        self.device_warning = None

        if request == "cpu":
            return "cpu"
        local, size = self.local_rank_and_size()  # collective: every rank, with a GPU or not
        n_gpu = wp.get_cuda_device_count()
        if request == "cuda":
            self._require_gpus(n_gpu)
        if n_gpu == 0:
            return "cpu"
        self.device_warning = shared_gpu_warning(size, n_gpu) if local == 0 else None
        if announce and self.device_warning:
            log.warning(self.device_warning)
        return f"cuda:{local % n_gpu}"

    def _require_gpus(self, n_gpu: int) -> None:
        """Raise ConfigError on every rank together if any rank sees no CUDA device (``cuda`` asked for).

        Collective (an allgather of each rank's device count), so a job whose nodes
        lack GPUs ends with exit 2 on every rank rather than one rank's abort.
        """
        lacking = [r for r, n in enumerate(self.allgather(n_gpu)) if n == 0]
        if not lacking:
            return
        from ..schema import ConfigError

        named = ", ".join(map(str, lacking[:8])) + (f" and {len(lacking) - 8} more" if len(lacking) > 8 else "")
        where = "here" if self.size == 1 else f"on rank(s) {named} of {self.size}"
        raise ConfigError(f"numerics.device = 'cuda' (or --device cuda), but Warp sees no CUDA device {where}; "
                          "allowed: 'auto' (a GPU where there is one, else the CPU), 'cpu'")


def launcher_rank() -> int:
    """This process's rank without initialising MPI: COMM_WORLD's where mpi4py has started it, else the
    launcher's environment (MPICH's PMI_RANK, Open MPI's OMPI_COMM_WORLD_RANK, PMIx's PMIX_RANK, Slurm's
    SLURM_PROCID), else 0."""
    mpi = sys.modules.get("mpi4py.MPI")
    if mpi is not None and mpi.Is_initialized() and not mpi.Is_finalized():
        return mpi.COMM_WORLD.Get_rank()
    for key in ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK", "SLURM_PROCID"):
        if os.environ.get(key, "").isdigit():
            return int(os.environ[key])
    return 0


def launcher_size() -> int:
    """The job's rank count as its launcher's environment gives it without initialising MPI (MPICH's
    PMI_SIZE, Open MPI's OMPI_COMM_WORLD_SIZE, Slurm's SLURM_NTASKS under srun), else 1."""
    keys = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE") + (("SLURM_NTASKS",) if "SLURM_PROCID" in os.environ else ())
    sizes = [int(os.environ[k]) for k in keys if os.environ.get(k, "").isdigit()]
    return max(sizes, default=1)


def abort_if_parallel(code: int, start: bool = False) -> None:
    """End every rank of a job of several with ``code`` (MPI_Abort) where MPI has started; else return.

    For a command interrupted outside the run's loop: a rank that returned would wait in MPI_Finalize for
    ranks still blocked in a collective, which cannot take Python's KeyboardInterrupt there. ``start``: where
    MPI has not started but the launcher says the job has several ranks, start it first (its MPI_Init meets
    the others'), so that a rank signalled before MPI does not leave the others in MPI_Init for good.
    """
    if start and "mpi4py.MPI" not in sys.modules and launcher_size() > 1:
        importlib.import_module("mpi4py.MPI")  # initialises MPI
    mpi = sys.modules.get("mpi4py.MPI")
    if mpi is not None and mpi.Is_initialized() and not mpi.Is_finalized() and mpi.COMM_WORLD.Get_size() > 1:
        sys.stderr.flush()
        mpi.COMM_WORLD.Abort(code)
        os._exit(code)  # MPICH's MPI_Abort can return before the launcher ends this rank (abort_on_error)


def shared_gpu_warning(ranks_on_node: int, n_gpu: int) -> str | None:
    """The warning for more ranks on one node than its GPUs, else None."""
    if ranks_on_node <= n_gpu:
        return None
    return (f"{ranks_on_node} ranks on this node share its {n_gpu} GPU(s): ranks on one card time-slice it "
            f"and run slower than one rank alone (benchmarks/results/gpu_notes.md, 2026-12-24); "
            f"start at most {n_gpu} rank(s) per node (mpiexec -n)")


class RankFilter(logging.Filter):
    """Rank 0 informs; other ranks only warn."""

    def __init__(self, rank: int):
        super().__init__()
        self.rank = rank

    def filter(self, record: logging.LogRecord) -> bool:
        record.rank = self.rank
        return self.rank == 0 or record.levelno >= logging.WARNING


def setup_logging(rank: int, logfile=None, level=logging.INFO) -> None:
    """Rank-aware logging to stderr (and rank 0's log file)."""
    root = logging.getLogger("distsph")
    root.setLevel(level)
    for h in list(root.handlers):
        root.removeHandler(h)
    fmt = logging.Formatter("[%(rank)d] %(message)s")
    handlers = [logging.StreamHandler()]
    if logfile is not None and rank == 0:
        handlers.append(logging.FileHandler(logfile))
    for h in handlers:
        h.addFilter(RankFilter(rank))
        h.setFormatter(fmt)
        root.addHandler(h)
    root.propagate = False
