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

Each task carries everything it runs: the scenario's text and overrides and the text of every
file it reads (a URDF or DH model, a CSV reference table, a stage-1 parameters file), which stand
in for those files on the worker while the task runs, under the paths the client names them by
(the results and messages are the client's). A worker therefore needs neither the scenario's
files nor the client's current folder, only the same dzlab wheel; the scheduler needs no dzlab at
all (a task is ``pickle.loads`` of bytes, its result plain bytes). A worker without dzlab answers
with an error naming itself and the cause.
"""

from __future__ import annotations

import pickle
import types
import uuid
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import dzlab
from dzlab import MonteCarlo, Scenario, SweepResult, _dzlab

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


def _entry(task: Dict[str, Any]) -> Tuple[Any, ...]:
    # Runs on the worker, shipped by value (see _by_value): it may not name dzlab before importing
    # it, so that a worker without dzlab can say so.
    try:
        from dzlab import distributed as here
    except ImportError as e:
        try:
            from distributed import get_worker

            where = "dask worker " + get_worker().address
        except Exception:
            where = "a dask worker"
        raise RuntimeError(f"{where}: cannot import dzlab ({e}): install the dzlab wheel on every worker") from None
    return here._run_task(task)


def _by_value(f: Any) -> Any:
    """``f`` as a function of no importable module, so that pickling it (cloudpickle) ships its
    code rather than a reference to this module."""
    g = types.FunctionType(f.__code__, {"__builtins__": __builtins__}, f.__name__)
    g.__module__ = "dzlab_task"
    g.__qualname__ = f.__name__
    return g


class _Call:
    """Unpickled, calls ``fn(task)``: what a task runs is ``pickle.loads(bytes)``, which the
    scheduler can handle without dzlab."""

    def __init__(self, fn: Any, task: Dict[str, Any]) -> None:
        self.fn, self.task = fn, task

    def __reduce__(self) -> Tuple[Any, Tuple[Any, ...]]:
        return self.fn, (self.task,)


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return "dask worker " + get_worker().address
    except Exception:
        return "this process"


def _run_task(task: Dict[str, Any]) -> Tuple[Any, ...]:
    """A task on the worker: its files overlaid, the chunk run; ``("ok", pickled result)`` or
    ``("error", pickled exception, text)``."""
    try:
        if task["version"] != dzlab.__version__:
            raise dzlab.DzlabError(
                f"{_worker_name()}: dzlab {dzlab.__version__} is installed, the client has {task['version']}: "
                "install the same dzlab wheel on every worker"
            )
        overlay = _dzlab._overlay(task["files"])
        try:
            sc = _dzlab._scenario(task["path"], task["raw"], task["set"])
            if task["op"] == "montecarlo":
                first, n, seed, dist = task["args"]
                r: Any = dzlab.montecarlo(sc, draws=n, seed=seed, dist=dist, start=first)
            else:
                vary, first, stop = task["args"]
                r = _dzlab.sweep(sc, vary, first, stop)
        finally:
            overlay.close()
        return ("ok", pickle.dumps(r))
    except Exception as e:
        text = f"{type(e).__name__}: {e}"
        try:
            return ("error", pickle.dumps(e), text)
        except Exception:
            return ("error", None, text)


def _submit(client: Any, scenario: Scenario, files: List[Tuple[str, str]], op: str, args: Tuple[Any, ...]) -> Any:
    task = {
        "version": dzlab.__version__,
        "op": op,
        "path": scenario.path,
        "raw": scenario.source,
        "set": scenario.set,
        "files": files,
        "args": args,
    }
    import cloudpickle  # a dependency of dask

    blob = cloudpickle.dumps(_Call(_by_value(_entry), task))
    return client.submit(pickle.loads, blob, pure=False, key=f"dzlab-{op}-{args[0] if op == 'montecarlo' else args[1]}-{uuid.uuid4().hex}")


def _gather(client: Any, futures: List[Any]) -> List[Any]:
    out = []
    for r in client.gather(futures):
        if r[0] == "ok":
            out.append(pickle.loads(r[1]))
            continue
        e = None
        if r[1] is not None:
            try:
                e = pickle.loads(r[1])
            except Exception:
                e = None
        raise e if isinstance(e, BaseException) else RuntimeError(r[2])
    return out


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
    draws, start, seed = _dzlab._montecarlo_args(draws, start, seed)  # DzlabError naming a bad one
    dist = None if dist is None else (dict(dist) if isinstance(dist, Mapping) else list(dist))
    size = chunk or _default_chunk(draws, client)
    files = _dzlab._files(scenario)
    futures = [_submit(client, scenario, files, "montecarlo", (k, n, seed, dist)) for k, n in chunks(start, draws, size)]
    return dzlab.merge_montecarlo(_gather(client, futures))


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
    files = _dzlab._files(scenario)
    futures = [_submit(client, scenario, files, "sweep", (vary, k, k + n)) for k, n in chunks(0, runs, size)]
    return dzlab.merge_sweeps(_gather(client, futures))
