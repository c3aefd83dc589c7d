"""Where the slab cuts go: equal particle counts per rank.

Works on a global histogram of particle x (each rank bins its own particles,
the distributor sums the bins), so no rank ever sees all positions. Cuts are
kept at least ``min_width`` apart and inside the tank; ranks beyond the fluid
get empty slabs, which the solver handles (they own nothing and still take
part in every collective).
"""

from __future__ import annotations

import numpy as np


def cuts_from_histogram(counts: np.ndarray, edges: np.ndarray, n_ranks: int,
                        min_width: float) -> tuple[float, ...]:
    """Interior cuts [m] that split the histogram into n_ranks equal shares."""
    if n_ranks == 1:
        return ()
    counts = np.asarray(counts, dtype=np.float64)
    cum = np.concatenate([[0.0], np.cumsum(counts)])
    total = cum[-1]
    if total <= 0:
        targets = np.linspace(edges[0], edges[-1], n_ranks + 1)[1:-1]
    else:
        shares = total * np.arange(1, n_ranks) / n_ranks
        targets = np.interp(shares, cum, edges)
    return _spread(targets, edges[0], edges[-1], min_width)


def _spread(cuts: np.ndarray, lo: float, hi: float, min_width: float) -> tuple[float, ...]:
    """Push cuts apart to min_width, forwards then backwards, inside [lo, hi]."""
    cuts = np.array(cuts, dtype=np.float64)
    n = len(cuts)
    if problem := too_many_slabs(n + 1, hi - lo, min_width):
        raise ValueError(problem)
    prev = lo
    for k in range(n):
        cuts[k] = max(cuts[k], prev + min_width)
        prev = cuts[k]
    nxt = hi
    for k in range(n - 1, -1, -1):
        cuts[k] = min(cuts[k], nxt - min_width)
        nxt = cuts[k]
    return tuple(float(c) for c in cuts)


def too_many_slabs(n_ranks: int, span: float, min_width: float) -> str | None:
    """Why n_ranks slabs of at least min_width [m] do not fit in span [m], or None when they do."""
    if n_ranks == 1 or n_ranks * min_width <= span:  # one rank has no cut
        return None
    most = most_slabs(span, min_width)
    return (f"{n_ranks} slabs of at least delta = {min_width:.4g} m do not fit along the tank (its lattice "
            f"columns span {span:.4g} m): use at most {most} rank{'s' if most > 1 else ''}")


def rank_count_problem(cfg, n_ranks: int) -> str | None:
    """Why the case ``cfg`` cannot be cut into n_ranks slabs (each at least delta wide), or None."""
    from ..geometry import column_span

    problem = too_many_slabs(n_ranks, column_span(cfg), cfg.resolution.delta)
    return problem and (f"{problem} (resolution.delta = {cfg.resolution.delta:g} m, domain.length = "
                        f"{cfg.domain.length:g} m)")


def most_slabs(span: float, min_width: float) -> int:
    """The most slabs of at least min_width [m] that span [m] holds (at least one)."""
    most = max(int(span // min_width), 1)
    return most + 1 if (most + 1) * min_width <= span else most


def imbalance(counts_per_rank) -> float:
    """max/mean - 1 of the owned counts (0 is perfect balance)."""
    c = np.asarray(counts_per_rank, dtype=np.float64)
    mean = c.mean() if c.size else 0.0
    return float(c.max() / mean - 1.0) if mean > 0 else 0.0
