"""Collective helpers that turn a failure on one rank into an error on every rank.

A writer that raised on one rank while the others wait in the next collective call
would hang the run. Each step of the writers is therefore run through
``run_on_all`` (every rank works, then all learn who failed and every result),
``run_each`` (the same, each rank keeps its own result) or ``run_on_root``
(rank 0 works, then broadcasts the outcome); all raise on every rank if any failed.
"""

from __future__ import annotations

import logging
from typing import Any, Callable

logger = logging.getLogger(__name__)


class CollectiveIOError(RuntimeError):
    """An I/O step failed on at least one rank; raised on every rank."""


def _attempt(fn: Callable[..., Any], args, kwargs) -> tuple[Exception | None, Any]:
    try:
        return None, fn(*args, **kwargs)
    except Exception as exc:  # noqa: BLE001 - reported to every rank below
        logger.error("I/O step %s failed on this rank: %r", getattr(fn, "__name__", fn), exc)
        return exc, None


def _raise_if_failed(errors: list[tuple[int, str]], local: Exception | None, what: str) -> None:
    if not errors:
        return
    text = "; ".join(f"rank {rank}: {msg}" for rank, msg in errors)
    raise CollectiveIOError(f"{what} failed ({text})") from local


def run_on_all(comm, fn: Callable[..., Any], *args, **kwargs) -> list[Any]:
    """Run ``fn(*args, **kwargs)`` on every rank; return the list of all ranks' results.

    Collective (one ``allgather``); results must be small and picklable.
    Raises ``CollectiveIOError`` on every rank when ``fn`` raised on any rank.
    """
    local, result = _attempt(fn, args, kwargs)
    outcomes = comm.allgather((None if local is None else repr(local), result))
    errors = [(rank, msg) for rank, (msg, _) in enumerate(outcomes) if msg is not None]
    _raise_if_failed(errors, local, getattr(fn, "__name__", "I/O step"))
    return [res for _, res in outcomes]


def run_each(comm, fn: Callable[..., Any], *args, **kwargs) -> Any:
    """Run ``fn(*args, **kwargs)`` on every rank; return this rank's own result.

    Like ``run_on_all`` but only the error status travels (for large results).
    """
    local, result = _attempt(fn, args, kwargs)
    messages = comm.allgather(None if local is None else repr(local))
    errors = [(rank, msg) for rank, msg in enumerate(messages) if msg is not None]
    _raise_if_failed(errors, local, getattr(fn, "__name__", "I/O step"))
    return result


def run_on_root(comm, fn: Callable[..., Any], *args, **kwargs) -> Any:
    """Run ``fn(*args, **kwargs)`` on rank 0 only; broadcast and return its result.

    Collective (one ``bcast``). Raises ``CollectiveIOError`` on every rank when
    ``fn`` raised on rank 0.
    """
    local, result = (None, None)
    if comm.rank == 0:
        local, result = _attempt(fn, args, kwargs)
    msg, result = comm.bcast((None if local is None else repr(local), result), root=0)
    _raise_if_failed([] if msg is None else [(0, msg)], local, getattr(fn, "__name__", "I/O step"))
    return result


def agreed_spec(descriptions: list[tuple[int, dict]]) -> dict:
    """Return the field description every rank agrees on, from (row count, spec) per rank.

    ``spec`` maps field name -> a description (dtype, trailing shape...). All ranks
    must pass the same names; the ranks that hold rows must pass equal descriptions
    (an empty rank's dtype is not trusted). Raises ``ValueError`` otherwise.
    """
    names = {tuple(sorted(spec)) for _, spec in descriptions}
    if len(names) > 1:
        raise ValueError(f"ranks passed different field names: {sorted(names)}")
    filled = [spec for n, spec in descriptions if n > 0] or [descriptions[0][1]]
    for spec in filled[1:]:
        if spec != filled[0]:
            raise ValueError(f"ranks passed different dtypes or shapes: {filled[0]} and {spec}")
    return filled[0]
