"""Fixtures: the repository root, the `dzlab` binary (env DZLAB_BIN, default target/release/dzlab)
and a helper that runs it."""

from __future__ import annotations

import csv
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]


def scenario(name: str) -> str:
    """A scenario file of the checkout, as a path string (errors name it so)."""
    return str(ROOT / "scenarios" / name)


@pytest.fixture(scope="session")
def dzlab_bin() -> str:
    b = os.environ.get("DZLAB_BIN", str(ROOT / "target" / "release" / "dzlab"))
    if not Path(b).exists():
        pytest.fail(f"the dzlab binary {b} does not exist: build it (cargo build --release) or set DZLAB_BIN")
    return b


@pytest.fixture()
def cli(dzlab_bin):
    """Runs `dzlab ARGS...`; returns the CompletedProcess (text)."""

    def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
        p = subprocess.run([dzlab_bin, *args], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise AssertionError(f"dzlab {' '.join(args)} failed: {p.stderr}")
        return p

    return run


def read_csv(path: Path, strings=("termination", "error")) -> dict:
    """A CSV file as the Python API's tables: int64 `draw`/`run`, float64 where every cell is a
    number or empty (NaN; `float()` of Rust's shortest round-trip text is exact), else strings."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    out = {}
    for i, name in enumerate(header):
        cells = [r[i] for r in body]
        if name in ("draw", "run"):
            out[name] = np.array([int(c) for c in cells], dtype=np.int64)
            continue
        if name not in strings:
            try:
                out[name] = np.array([float(c) if c else np.nan for c in cells], dtype=np.float64)
                continue
            except ValueError:
                pass
        out[name] = cells
    return out


def same_bits(a, b) -> bool:
    """Equal bit for bit (NaN included) for float arrays; equal otherwise."""
    if isinstance(a, np.ndarray) and a.dtype == np.float64:
        b = np.asarray(b, dtype=np.float64)
        return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))
    if isinstance(a, np.ndarray):
        return np.array_equal(a, np.asarray(b))
    return list(a) == list(b)


def assert_same_table(got: dict, want: dict) -> None:
    assert list(got) == list(want), "columns differ"
    for k in want:
        assert same_bits(got[k], want[k]), f"column {k} differs"
