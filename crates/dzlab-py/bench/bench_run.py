"""timeit of one 20-s RASMC run through Python, the counterpart of `cargo bench -p dzlab --bench
run` (prepared_run_rasmc_20s): the scenario is loaded once; `Scenario.run()` clones it, runs it with
the GIL released (build, loop, trace, metrics) and wraps the result. Also timed: the same call
plus reading `run.trace` (the columns handed to NumPy) and `run.metrics` (the dict).

    python crates/dzlab-py/bench/bench_run.py [repeats]
"""

import statistics
import sys
import timeit
from pathlib import Path

import dzlab

ROOT = Path(__file__).resolve().parents[3]
sc = dzlab.load(str(ROOT / "scenarios" / "ffsgr_rasmc.toml"))
reps = int(sys.argv[1]) if len(sys.argv) > 1 else 50
for _ in range(5):
    sc.run()


def with_arrays():
    r = sc.run()
    r.trace
    r.metrics


for label, f in [("Scenario.run()", sc.run), ("Scenario.run() + .trace + .metrics", with_arrays)]:
    t = timeit.repeat(f, number=1, repeat=reps)
    print(f"{label:<40} median {1e3 * statistics.median(t):8.3f} ms  min {1e3 * min(t):8.3f} ms  ({reps} runs)")
