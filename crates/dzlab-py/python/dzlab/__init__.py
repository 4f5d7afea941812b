"""dzlab for Python: dead-zone control scenarios, runs, sweeps and Monte Carlo studies.

Every function calls the same Rust code as the ``dzlab`` command line, so results equal the
command's files bit for bit and errors are its one-line messages, raised as :class:`DzlabError`
(a ``ValueError``)::

    import dzlab
    sc = dzlab.load("scenarios/ffsgr_rasmc.toml", set={"controller.estimator.k1": 0.001})
    run = sc.run()                      # the GIL is released while it runs
    run.trace["q_1"], run.metrics["joints"][0]["rms_error"], run.termination

    mc = dzlab.montecarlo(sc, draws=200, seed=1, dist={"plant.m2": "uniform(1.5, 2.5)"})
    print(mc.summary_text())            # rates with 95 % Wilson intervals, quantiles

``dzlab.distributed`` runs sweeps and Monte Carlo studies on a Dask cluster.
"""

from __future__ import annotations

import os
from typing import Any, Mapping, Sequence, Union

from . import _dzlab
from ._dzlab import (
    DzlabError,
    MonteCarlo,
    Run,
    Scenario,
    SweepResult,
    __version__,
    builtin,
    from_dict,
    merge_montecarlo,
    merge_sweeps,
    scenarios,
)

__all__ = [
    "DzlabError",
    "MonteCarlo",
    "Run",
    "Scenario",
    "SweepResult",
    "__version__",
    "builtin",
    "from_dict",
    "identify",
    "load",
    "loads",
    "merge_montecarlo",
    "merge_sweeps",
    "montecarlo",
    "reproduce",
    "scenarios",
    "sweep",
]

Set = Union[Mapping[str, Any], Sequence[str], None]


def load(source: Union[str, "os.PathLike[str]", Mapping[str, Any]], set: Set = None) -> Scenario:
    """Loads and validates a scenario of any kind, with the overrides ``set``.

    ``source`` is a path (``str`` or ``os.PathLike``), a dict of the TOML tables, or a TOML text: a
    ``str`` that is not an existing file and either spans several lines or contains ``=`` but no
    path separator and no ``.toml`` ending. Any other ``str`` is a path, and a path that does not
    exist raises :class:`DzlabError` naming it (``dzlab run``'s message). ``set`` maps key paths as
    ``dzlab run --set`` takes them (``"actuator[0].dead_zone.d_plus"``) to values: numbers, bools,
    lists, dicts and NumPy scalars and arrays (``np.float64(3.0)``, ``np.array([1.0, 2.0])``, as
    their ``tolist()``) become TOML, a ``str`` is taken as ``--set`` takes its text (TOML, or a bare
    string). A list of ``"KEY=VALUE"`` strings works too.
    """
    if isinstance(source, Mapping):
        return from_dict(dict(source), set=set)
    if isinstance(source, str) and _is_text(source):
        return _dzlab.load(text=source, set=set)
    return _dzlab.load(path=os.fspath(source), set=set)


def _is_text(source: str) -> bool:
    """Whether :func:`load` takes the ``str`` ``source`` as a TOML text rather than a path."""
    if os.path.exists(source):
        return False
    if "\n" in source:
        return True
    path_like = "/" in source or os.sep in source or source.rstrip().lower().endswith(".toml")
    return "=" in source and not path_like


def loads(text: str, set: Set = None, name: str = "<string>") -> Scenario:
    """Loads a scenario from its TOML text (``name`` names it in messages)."""
    return _dzlab.load(text=text, set=set, name=name)


def sweep(scenario: Scenario, vary: Union[Mapping[str, Sequence[Any]], Sequence[str]]) -> SweepResult:
    """``dzlab sweep``: the scenario over the product of ``vary`` (key → values; the first key
    varies slowest), every combination validated first, the runs in parallel."""
    return _dzlab.sweep(scenario, vary)


def montecarlo(
    scenario: Scenario,
    draws: int,
    seed: int,
    dist: Union[Mapping[str, str], Sequence[str], None] = None,
    start: int = 0,
    batch: bool = True,
) -> MonteCarlo:
    """``dzlab montecarlo``: draws ``start .. start + draws`` of the scenario with its
    ``[montecarlo.draws]`` table and ``dist`` (key → ``"uniform(a, b)"``, ``"normal(mu, sigma[,
    lo, hi])"`` or ``"lognormal(mu, sigma[, lo, hi])"``; it wins on the same key). Draw ``i``
    depends on ``(seed, i, key)`` only. Draws of a 2-link RASMC file run four at a time in the
    batched loop (the same bits as one by one); ``batch=False`` runs each on its own
    (``--no-batch``). ``draws`` is in ``1 ..= 1_000_000``, ``start`` and ``seed`` are ``>= 0``
    (else :class:`DzlabError` naming the argument and its range).

    The result names the draws that did not complete (``mc.failed``: draw, termination, why), the
    draws each metric's quantiles cover (``mc.quantile_draws``; a convergence time's: the draws
    that converged, also ``mc.converged_draws``), and ``mc.rerun(i)`` runs draw ``i`` again with its
    trace, as ``dzlab montecarlo FILE --start i --draws 1 --traces`` does."""
    return _dzlab.montecarlo(scenario, draws, seed, dist, start, batch)


def identify(
    t: Any,
    u: Any,
    q: Any,
    scenario: Union[str, "os.PathLike[str]", None] = None,
    arm: str = "master",
    out: Union[str, "os.PathLike[str]", None] = None,
    allow_partial: bool = False,
) -> dict:
    """Offline dead-zone identification from arrays (``dzlab identify``'s RLS): ``t`` (n,),
    ``u`` and ``q`` (n, 2) the command held from each sample on and the measured angles. The
    stage-1 ``scenario`` gives the arm, gain, RLS and window (default: the built-in
    ``teleop_stage1.toml``); with ``out`` the parameters file is written as the command writes
    it. Returns the estimates per joint, their 95 % half-widths, the stop rule's time, each
    direction's verdict: ``status`` (``identified``, ``not excited``, ``drive saturated``,
    ``interval too wide``, ``learnt inside its band``), ``identified``, ``reason`` (one line),
    ``half_width_percent`` (the larger relative 95 % half-width of slope and offset) and
    ``saturated_percent``; then
    ``unidentified`` and warnings. A direction is identified only when its 95 % interval is within
    the stage-1 scenario's ``estimator.identified_within`` (default 2 %).
    A direction not identified raises :class:`DzlabError` (as ``dzlab identify`` exits 1) unless
    ``allow_partial=True``, which returns (and writes) the result with those directions marked."""
    import numpy as np

    t = np.ascontiguousarray(t, dtype=np.float64)
    u = np.ascontiguousarray(u, dtype=np.float64)
    q = np.ascontiguousarray(q, dtype=np.float64)
    sc = None if scenario is None else os.fspath(scenario)
    o = None if out is None else os.fspath(out)
    return _dzlab.identify(t, u, q, sc, arm, o, allow_partial)


def reproduce(
    study: str,
    out: Union[str, "os.PathLike[str]"],
    scenarios: Union[str, "os.PathLike[str]", None] = None,
    set: Set = None,
    quiet: bool = True,
) -> dict:
    """``dzlab reproduce STUDY --out OUT``: runs a built-in study (``ffsgr``, ``ffsgr-6dof``,
    ``teleop``, ``actor-critic``, ``servo``), writes its files and returns ``report.json``.
    Quiet by default (warnings only); ``quiet=False`` prints the command's tables (stdout) and
    where the outputs are (stderr), as ``dzlab reproduce`` does."""
    sc = None if scenarios is None else os.fspath(scenarios)
    return _dzlab.reproduce(study, os.fspath(out), sc, set, quiet)
