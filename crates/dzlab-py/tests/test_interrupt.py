"""Ctrl-C stops `run`, `sweep`, `montecarlo`, `reproduce` and `identify` within 0.5 s as `KeyboardInterrupt` (never a
`PanicException`), in a fresh interpreter and in one that has run before, and the next call works;
`[output]` is honoured as `dzlab run` honours it: `trace_every` (the CLI's rows, bit for bit, and
its memory), `format` (`Run.write` writes the CLI's bytes) and the size guard (its message)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import dzlab
from conftest import read_csv, same_bits, scenario

RASMC = scenario("ffsgr_rasmc.toml")

# A child interpreter: SIGINT from a timer thread `delay` s into a long call; prints one JSON
# line per call: the exception's type and the time from the signal to it.
CHILD = textwrap.dedent(
    """
    import json, os, signal, sys, threading, time
    import dzlab

    def tasks():
        return len(os.listdir("/proc/self/task"))

    def interrupted(call, delay=0.3):
        sent = []
        def fire():
            sent.append(time.perf_counter())
            os.kill(os.getpid(), signal.SIGINT)
        timer = threading.Timer(delay, fire)
        timer.start()
        try:
            call()
            kind = "returned"
        except BaseException as e:  # KeyboardInterrupt wanted; a PanicException is not an Exception
            kind = type(e).__module__ + "." + type(e).__qualname__
        late = time.perf_counter() - sent[0] if sent else None
        timer.join()
        # Thread.join() returns before the timer's OS thread has exited: wait (at most 2 s) until
        # /proc/self/task no longer lists it, so that the count below is only what dzlab left
        # (seen once in CI: the timer counted as a thread left behind).
        end = time.perf_counter() + 2.0
        while str(timer.native_id) in os.listdir("/proc/self/task") and time.perf_counter() < end:
            time.sleep(0.005)
        return {"kind": kind, "latency": late}

    rasmc, warm, calls = sys.argv[1], sys.argv[2] == "warm", sys.argv[3:]
    long = dzlab.load(rasmc, set={"duration": 3600.0, "output.trace_every": 10})
    short = dzlab.load(rasmc, set={"duration": 0.2})
    if warm:
        short.run()
    before = tasks()
    dist = {"plant.m2": "uniform(1.5, 2.5)"}
    work = {
        "run": long.run,
        "sweep": lambda: dzlab.sweep(long, vary={"plant.m2": [1.5, 2.0, 2.5, 3.0]}),
        "montecarlo": lambda: dzlab.montecarlo(long, draws=8, seed=1, dist=dist),
        # Study A with 60-s runs: uninterrupted it outlasts the 0.3-s timer on an idle machine too
        # (the study as built in takes about 0.3 s, so the timer could fire after it returned).
        "reproduce": lambda: dzlab.reproduce("ffsgr", out=os.environ["DZLAB_TEST_OUT"], set={"duration": 60.0}),
        # Study C: 3.7 s uninterrupted.
        "reproduce_ac": lambda: dzlab.reproduce("actor-critic", out=os.environ["DZLAB_TEST_OUT"]),
        "identify": lambda: dzlab.identify(*LOG),
    }
    if "identify" in calls:
        # 2 M samples (about 3 s of RLS): a 1-kHz log of an excited, moving pair of joints.
        import numpy as np
        n = 2_000_000
        t = np.arange(n) * 1e-3
        u = np.stack([30 * np.sin(0.7 * t), 20 * np.sin(0.9 * t + 1)], axis=1)
        LOG = (t, u, np.stack([0.5 * np.sin(0.7 * t), 0.4 * np.sin(0.9 * t)], axis=1))
    out = []
    for c in calls:
        r = interrupted(work[c])
        # A joined thread can stay listed in /proc/self/task for a moment after join() returned
        # (the kernel reaps it after it wakes the joiner; seen once in CI after `reproduce`: one
        # task more than Rayon's pool): a thread left behind is one still listed 2 s later.
        end = time.perf_counter() + 2.0
        while tasks() - before > (os.cpu_count() or 1) and time.perf_counter() < end:
            time.sleep(0.005)
        r["threads_left"] = tasks() - before
        # The next call works and gives what a clean process gives.
        r["after"] = short.run().metrics
        r["sweep_after"] = len(dzlab.sweep(short, vary={"plant.m2": [1.5, 2.0]}))
        out.append(r)
    print(json.dumps(out))
    """
)


def child(tmp_path: Path, warm: bool, *calls: str) -> list:
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    p = subprocess.run(
        [sys.executable, str(script), RASMC, "warm" if warm else "fresh", *calls],
        capture_output=True, text=True, timeout=120, env={**os.environ, "DZLAB_TEST_OUT": str(tmp_path / "out")},
    )
    assert p.returncode == 0, p.stderr
    assert "PanicException" not in p.stderr and "panicked" not in p.stderr, p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    print("\n" + ", ".join(f"{c}: {r['kind']} after {1e3 * r['latency']:.0f} ms" for c, r in zip(calls, out)))
    return out


def check(results: list, calls: tuple) -> None:
    clean = dzlab.load(RASMC, set={"duration": 0.2}).run().metrics
    for c, r in zip(calls, results):
        assert r["kind"] == "builtins.KeyboardInterrupt", (c, r)
        assert r["latency"] < 0.5, f"{c}: KeyboardInterrupt {r['latency']:.3f} s after SIGINT"
        assert r["after"] == clean, c
        assert r["sweep_after"] == 2, c
        # Rayon's pool (a sweep or Monte Carlo starts it) stays; no work thread does.
        assert r["threads_left"] <= (os.cpu_count() or 1), (c, r)


def test_ctrl_c_in_a_fresh_interpreter(tmp_path: Path) -> None:
    # The first interrupt of a process (it was a PanicException: NumPy's API loaded under a
    # pending KeyboardInterrupt); then again in the same process, sweep and Monte Carlo.
    calls = ("run", "sweep", "montecarlo")
    check(child(tmp_path, False, *calls), calls)


def test_ctrl_c_after_runs(tmp_path: Path) -> None:
    calls = ("sweep", "run", "run")
    check(child(tmp_path, True, *calls), calls)


def test_ctrl_c_during_reproduce_and_identify(tmp_path: Path) -> None:
    # Every engine run polls the process-wide flag (the studies' runs too) and so does the
    # identification's RLS loop: the bound holds for them as for run.
    calls = ("reproduce_ac", "identify", "reproduce")
    check(child(tmp_path, False, *calls), calls)
    # An interrupted study never looks complete: stopped before it wrote anything, it leaves no
    # folder it created; stopped after (the interrupt's timing decides), the folder's manifest
    # lists what it wrote and says complete: false, and no report.json claims a finished study.
    out = tmp_path / "out"
    if out.exists():
        m = json.loads((out / "manifest.json").read_text())
        assert m["complete"] is False, m
        assert all((out / f).is_file() for f in m["files"]), m
        assert not (out / "report.json").exists()


def test_no_work_thread_left_after_an_interrupted_run(tmp_path: Path) -> None:
    [r] = child(tmp_path, True, "run")
    assert r["kind"] == "builtins.KeyboardInterrupt" and r["threads_left"] == 0, r


@pytest.mark.parametrize("fmt", ["csv", "arrow"])
def test_output_trace_every_and_format_as_the_cli(cli, tmp_path: Path, fmt: str) -> None:
    set_ = {"duration": 3.0, "output.trace_every": 7, "output.format": fmt}
    cli("run", RASMC, "--out", str(tmp_path), "--no-plots", *[
        a for k, v in set_.items() for a in ("--set", f"{k}={json.dumps(v)}")
    ])
    run = dzlab.load(RASMC, set=set_).run()
    # 3000 periods, every 7th sample and the last: 0, 7, ..., 2996, 3000.
    assert len(run) == 3000 // 7 + 2
    py = tmp_path / "py"
    run.write(py)
    name = "trace.csv" if fmt == "csv" else "trace.arrow"
    for f in (name, "metrics.json", "scenario.resolved.toml"):
        assert (py / f).read_bytes() == (tmp_path / f).read_bytes(), f
    assert not (py / ("trace.arrow" if fmt == "csv" else "trace.csv")).exists()
    if fmt == "csv":
        want = read_csv(tmp_path / "trace.csv")
        for k in want:
            assert same_bits(run.trace[k], want[k]), k
    assert run.metrics == json.loads((tmp_path / "metrics.json").read_text())


RSS = textwrap.dedent(
    """
    import json, resource, sys, time
    import dzlab
    t = time.perf_counter()
    run = dzlab.load(sys.argv[1], set={"duration": 3600.0, "output.trace_every": 10}).run()
    print(json.dumps({"rows": len(run), "s": time.perf_counter() - t,
                      "rss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
    """
)


def test_a_long_decimated_run_has_the_cli_rows_and_memory(dzlab_bin, tmp_path: Path) -> None:
    # 3.6 M control periods, every 10th kept: the CLI's rows, and not the whole trace in memory.
    script = tmp_path / "rss.py"
    script.write_text(RSS)
    p = subprocess.run([sys.executable, str(script), RASMC], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    py = json.loads(p.stdout)
    out = tmp_path / "cli"
    # The CLI's peak RSS, measured by a wrapper whose only child it is.
    wrapper = (
        "import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, capture_output=True); "
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
    )
    c = subprocess.run(
        [sys.executable, "-c", wrapper, dzlab_bin, "run", RASMC, "--out", str(out), "--no-plots",
         "--set", "duration=3600.0", "--set", "output.trace_every=10"],
        capture_output=True, text=True, timeout=300,
    )
    assert c.returncode == 0, c.stderr
    cli_kb = int(c.stdout)
    with open(out / "trace.csv") as f:
        cli_rows = sum(1 for _ in f) - 1
    assert py["rows"] == cli_rows == 360_001
    # The decimated trace itself (rows x columns x 8 bytes) is what Python holds beyond the
    # interpreter; the CLI holds its plot copy (16 MB) and write buffers.
    base = subprocess.run([sys.executable, "-c", "import resource, dzlab, numpy; dzlab.load(%r, set={'duration': 0.1}).run(); "
                           "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)" % RASMC],
                          capture_output=True, text=True, check=True)
    interp_kb = int(base.stdout)
    print(f"Python {py['rss_kb'] / 1024:.0f} MB (interpreter {interp_kb / 1024:.0f} MB), CLI {cli_kb / 1024:.0f} MB, "
          f"{py['rows']} rows, {py['s']:.1f} s")
    assert py["rss_kb"] - interp_kb < 2 * cli_kb, (py, interp_kb, cli_kb)


def test_the_size_guard_refuses_with_the_cli_text(cli, tmp_path: Path) -> None:
    p = cli("run", RASMC, "--out", str(tmp_path / "x"), "--no-plots", "--set", "duration=1e5", check=False)
    assert p.returncode != 0
    want = p.stderr.strip()
    assert want.startswith("error: ") and "over the limit" in want
    with pytest.raises(dzlab.DzlabError) as e:
        dzlab.load(RASMC, set={"duration": 1e5}).run()
    assert "error: " + str(e.value) == want
    # The limit is the command's --max-output-gb.
    with pytest.raises(dzlab.DzlabError, match="over the limit of 1 MB"):
        dzlab.load(RASMC).run(max_output_gb=0.001)


def test_a_panic_is_a_dzlab_error() -> None:
    for work in (True, False):
        with pytest.raises(dzlab.DzlabError, match="internal error .*a test panic"):
            dzlab._dzlab._panic(work)
    # The flag and the call counter are left as they were: the next call runs.
    assert dzlab.load(RASMC, set={"duration": 0.1}).run().termination == "completed"
