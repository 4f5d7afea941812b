"""Sweeps and Monte Carlo studies on a Dask cluster.

The draws (or grid runs) are cut into chunks; each chunk runs on a worker of a
``dask.distributed.Client`` as ``dzlab.montecarlo(..., start=K, draws=N)`` (resp. a range of the
grid), and the chunks are merged in order. Draw ``i`` depends only on ``(seed, i, key)``, so the
result equals the local run with the same seed bit for bit, whatever the chunking or the number
of workers::

    from dask.distributed import Client
    import dzlab, dzlab.distributed

    client = Client("tcp://scheduler:8786")          # an existing cluster, or Client() / LocalCluster
    sc = dzlab.load("scenarios/ffsgr_rasmc.toml")
    mc = dzlab.distributed.montecarlo(sc, draws=10_000, seed=1,
                                      dist={"plant.m2": "uniform(1.5, 2.5)"}, client=client)

The scenario travels with each task (its text and overrides); files it names (a URDF, a CSV
reference) must exist at the same path on the workers, and every worker needs the same dzlab
wheel installed.
"""

from __future__ import annotations

from typing import Any, List, Mapping, Optional, Sequence, Tuple, Union

import dzlab
from dzlab import MonteCarlo, Scenario, SweepResult

__all__ = ["chunks", "montecarlo", "sweep"]


def chunks(start: int, count: int, size: int) -> List[Tuple[int, int]]:
    """``(first, n)`` pieces of ``start .. start + count``, each of at most ``size``."""
    if size < 1:
        raise dzlab.DzlabError(f"chunk = {size}: allowed >= 1")
    return [(k, min(size, start + count - k)) for k in range(start, start + count, size)]


def _default_chunk(count: int, client: Any) -> int:
    try:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
    except Exception:  # a client without scheduler_info: one chunk per 4 x 1 worker
        workers = 1
    return max(1, -(-count // (4 * workers)))


def _mc_chunk(scenario: Scenario, first: int, n: int, seed: int, dist: Any) -> MonteCarlo:
    return dzlab.montecarlo(scenario, draws=n, seed=seed, dist=dist, start=first)


def _sweep_chunk(scenario: Scenario, vary: Any, first: int, stop: int) -> SweepResult:
    return dzlab._dzlab.sweep(scenario, vary, first, stop)


def montecarlo(
    scenario: Scenario,
    draws: int,
    seed: int,
    client: Any,
    dist: Union[Mapping[str, str], Sequence[str], None] = None,
    start: int = 0,
    chunk: Optional[int] = None,
) -> MonteCarlo:
    """:func:`dzlab.montecarlo` with the draws sent in chunks (``chunk`` draws each; default:
    about four chunks per worker) to the workers of ``client`` and merged: equal to the local
    study bit for bit. A bad setup raises the command's :class:`dzlab.DzlabError` from the
    workers."""
    dist = None if dist is None else (dict(dist) if isinstance(dist, Mapping) else list(dist))
    size = chunk or _default_chunk(draws, client)
    futures = [client.submit(_mc_chunk, scenario, k, n, seed, dist, pure=False) for k, n in chunks(start, draws, size)]
    return dzlab.merge_montecarlo(client.gather(futures))


def sweep(
    scenario: Scenario,
    vary: Union[Mapping[str, Sequence[Any]], Sequence[str]],
    client: Any,
    chunk: Optional[int] = None,
) -> SweepResult:
    """:func:`dzlab.sweep` with the grid's runs sent in chunks to the workers of ``client`` and
    merged in grid order: equal to the local sweep. Every combination is validated here first."""
    vary = {k: list(v) for k, v in vary.items()} if isinstance(vary, Mapping) else list(vary)
    runs = dzlab._dzlab.sweep_size(scenario, vary)
    size = chunk or _default_chunk(runs, client)
    futures = [
        client.submit(_sweep_chunk, scenario, vary, k, k + n, pure=False) for k, n in chunks(0, runs, size)
    ]
    return dzlab.merge_sweeps(client.gather(futures))
