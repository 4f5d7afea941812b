"""Type stubs of the extension module ``dzlab._dzlab`` (the Rust side of dzlab)."""

from os import PathLike
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Set = Union[Mapping[str, Any], Sequence[str], None]
_Vary = Union[Mapping[str, Sequence[Any]], Sequence[str]]
_Dist = Union[Mapping[str, str], Sequence[str], None]

class DzlabError(ValueError):
    """A dzlab error: the command line's one-line message."""

class Scenario:
    """A loaded, validated scenario of any kind (arm, teleoperation)."""

    @property
    def name(self) -> str: ...
    @property
    def kind(self) -> str:
        """``"arm"`` (studies A and C, chains) or ``"teleop"`` (study B)."""
    @property
    def path(self) -> str: ...
    @property
    def set(self) -> List[str]: ...
    @property
    def source(self) -> str: ...
    def to_toml(self) -> str: ...
    def with_set(self, set: _Set) -> Scenario: ...
    def run(self, max_output_gb: float = 2.0) -> Run:
        """Runs it as ``dzlab run`` does; the GIL is released while it runs and Ctrl-C raises
        ``KeyboardInterrupt`` within a fraction of a second. ``[output] trace_every`` decimates the
        trace kept (trace.csv's rows), ``[output] format`` is the file :meth:`Run.write` writes,
        and a run whose trace file would be over ``max_output_gb`` GB is refused first
        (:class:`DzlabError`, the command's message)."""

class Run:
    """A finished run: ``trace`` (trace.csv's columns), ``metrics`` (metrics.json), ``termination``.

    A Run pickles (Dask, multiprocessing): the restored one has the same trace, columns, metrics,
    termination and message; its :meth:`write` raises :class:`DzlabError` (it needs the run
    itself, which is not pickled)."""

    @property
    def trace(self) -> Dict[str, npt.NDArray[np.float64]]: ...
    @property
    def array(self) -> npt.NDArray[np.float64]:
        """The whole trace, rows x columns: the engine's buffer (``trace``'s columns are views of it)."""
    @property
    def columns(self) -> List[str]: ...
    @property
    def metrics(self) -> Dict[str, Any]: ...
    @property
    def termination(self) -> str:
        """``"completed"``, ``"diverged"`` or ``"non_finite"``."""
    @property
    def message(self) -> str: ...
    @property
    def name(self) -> str: ...
    def check(self) -> None:
        """Raises :class:`DzlabError` unless the run completed."""
    def write(self, out: Union[str, PathLike[str]]) -> None:
        """Writes trace.csv (or trace.arrow, per ``[output] format``), metrics.json and
        scenario.resolved.toml into ``out``: the bytes ``dzlab run --no-plots`` writes. A Run
        restored from a pickle refuses (:class:`DzlabError`)."""
    def to_pandas(self) -> Any: ...
    def __len__(self) -> int: ...

class SweepResult:
    @property
    def table(self) -> Dict[str, Union[npt.NDArray[Any], List[str]]]: ...
    @property
    def rows(self) -> List[Dict[str, Any]]: ...
    @property
    def axes(self) -> List[Tuple[str, List[str]]]: ...
    def to_pandas(self) -> Any: ...
    def to_csv(self) -> str: ...
    def __len__(self) -> int: ...

class MonteCarlo:
    @property
    def table(self) -> Dict[str, Union[npt.NDArray[Any], List[str]]]: ...
    @property
    def rows(self) -> List[Dict[str, Any]]: ...
    @property
    def summary(self) -> Dict[str, Any]: ...
    def summary_text(self) -> str: ...
    @property
    def start(self) -> int: ...
    @property
    def draws(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def failed(self) -> List[Dict[str, Any]]:
        """The draws that did not complete, in draw order: ``{"draw": int, "termination": str,
        "why": str}`` (``why``: the loader's message of an ``invalid`` draw, else
        ``"diverged after T s simulated"`` and the like). :meth:`rerun` runs one again."""
    @property
    def converged_draws(self) -> Dict[str, List[int]]:
        """Per joint (``"joint_1"``, ...; arm scenarios), the draws whose joint converged: the
        ``count`` of ``summary["convergence"]``."""
    @property
    def quantile_draws(self) -> Dict[str, List[int]]:
        """Per metric of ``summary["metrics"]``, the draws its count, p05/p50/p95 and mean are
        taken over: those that ran (not ``invalid``) and have a value. A convergence time has one
        only where that joint converged, so its quantiles cover the converged draws only."""
    def rerun(self, draw: int, max_output_gb: float = 2.0) -> Run:
        """Runs draw ``draw`` (in ``start .. start + draws``) again, alone and with its trace, as
        ``dzlab montecarlo FILE --start DRAW --draws 1 --traces`` does: the same drawn values and
        overrides, so its metrics are the draw's row's (``rows``). An ``invalid`` draw raises its
        :class:`DzlabError`."""
    def to_pandas(self) -> Any: ...
    def to_csv(self) -> str: ...
    def write(self, out: Union[str, PathLike[str]]) -> None:
        """Writes montecarlo.csv, montecarlo.json and summary.json into ``out``, as ``dzlab
        montecarlo`` does."""
    def __len__(self) -> int: ...

def load(
    path: Optional[Union[str, PathLike[str]]] = None,
    text: Optional[str] = None,
    set: _Set = None,
    name: Optional[str] = None,
) -> Scenario: ...
def builtin(name: str, set: _Set = None) -> Scenario:
    """A built-in scenario by file name (one of :func:`scenarios`), e.g. ``"ffsgr_rasmc.toml"``."""
def scenarios() -> List[str]:
    """The names of the built-in scenarios, sorted: the top-level files of the repository's
    ``scenarios/`` embedded in the module (what :func:`builtin` loads)."""
def from_dict(table: Mapping[str, Any], set: _Set = None, name: Optional[str] = None) -> Scenario: ...
def sweep_size(scenario: Scenario, vary: _Vary) -> int: ...
def sweep(scenario: Scenario, vary: _Vary, start: Optional[int] = None, stop: Optional[int] = None) -> SweepResult: ...
def merge_sweeps(parts: Sequence[SweepResult]) -> SweepResult: ...
def montecarlo(
    scenario: Scenario, draws: int, seed: int, dist: _Dist = None, start: int = 0, batch: bool = True
) -> MonteCarlo:
    """``draws`` in ``1 ..= 1_000_000``, ``start`` and ``seed`` ``>= 0``; else :class:`DzlabError`
    naming the argument and its range."""
def merge_montecarlo(parts: Sequence[MonteCarlo]) -> MonteCarlo: ...
def identify(
    t: npt.NDArray[np.float64],
    u: npt.NDArray[np.float64],
    q: npt.NDArray[np.float64],
    scenario: Optional[str] = None,
    arm: str = "master",
    out: Optional[str] = None,
    allow_partial: bool = False,
) -> Dict[str, Any]: ...
def reproduce(
    study: str, out: str, scenarios: Optional[str] = None, set: _Set = None, quiet: bool = True
) -> Dict[str, Any]:
    """Quiet by default (warnings only); ``quiet=False`` prints what ``dzlab reproduce`` prints."""
