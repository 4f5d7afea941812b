"""Runs the 20-s RASMC scenario N times through Python (`Scenario.run()`, optionally reading
`.trace` and `.metrics`): the driver for instruction counts under callgrind, the counterpart of
`DZLAB_BENCH_RUNS=N` on `cargo bench -p dzlab --bench run`'s binary.

    python run_n.py N [arrays]
"""

import sys
from pathlib import Path

import dzlab

ROOT = Path(__file__).resolve().parents[3]
sc = dzlab.load(str(ROOT / "scenarios" / "ffsgr_rasmc.toml"))
arrays = len(sys.argv) > 2 and sys.argv[2] == "arrays"
for _ in range(int(sys.argv[1])):
    r = sc.run()
    if arrays:
        r.trace
        r.metrics
