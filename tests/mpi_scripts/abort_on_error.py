"""Distributor.abort_on_error on 2 ranks. MODE "one": rank 1 raises while rank 0 waits in a barrier; the job
must end (MPI_Abort), not hang. MODE "all": both ranks raise a collective type, which passes through."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from distsph.decomp.distributor import Distributor, setup_logging  # noqa: E402


def main(mode: str):
    dist = Distributor()
    setup_logging(dist.rank)
    if mode == "one":
        with dist.abort_on_error():
            if dist.rank == 1:
                raise RuntimeError("boom on rank 1")
            dist.barrier()  # never returns without the abort
        print(f"rank {dist.rank} left the barrier", flush=True)
        sys.exit(0)
    try:
        with dist.abort_on_error(collective=(KeyError,)):
            raise KeyError(f"rank {dist.rank}")
    except KeyError:
        print(f"rank {dist.rank}: collective error passed through", flush=True)


if __name__ == "__main__":
    main(sys.argv[1])
