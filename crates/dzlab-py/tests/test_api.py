"""The API's edges (issue 27): NumPy values in `set=`, clear errors for bad draw counts and missing
paths, `Run` pickles, `reproduce` is quiet unless asked, `scenarios()` lists the built-ins, and a
Monte Carlo study names its failed draws, reruns one exactly and says which draws its quantiles
cover."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

import dzlab
import dzlab.distributed
from conftest import ROOT, read_csv, same_bits, scenario

RASMC = scenario("ffsgr_rasmc.toml")
PD = scenario("ffsgr_pd.toml")


def test_set_takes_numpy_scalars_and_arrays() -> None:
    native = {"duration": 0.5, "seed": 3, "controller.sliding.ks": [2.0, 2.5], "controller.sliding.kg": [20, 30]}
    numpy = {
        "duration": np.float64(0.5),
        "seed": np.int64(3),
        "controller.sliding.ks": np.array([2.0, 2.5]),
        "controller.sliding.kg": np.array([20, 30]),
    }
    want = dzlab.load(RASMC, set=native).to_toml()
    assert dzlab.load(RASMC, set=numpy).to_toml() == want
    assert dzlab.load(RASMC).with_set(numpy).to_toml() == want
    # An int64 stays an integer (seed is one), a float array a list of floats.
    assert "seed = 3\n" in want and "ks = [2.0, 2.5]" in want
    # vary= as before, with arrays of values.
    assert dzlab._dzlab.sweep_size(dzlab.load(RASMC), {"plant.m2": np.array([1.5, 2.5]), "seed": np.arange(2)}) == 4


def cli_error(cli, *args: str) -> str:
    p = cli(*args, check=False)
    assert p.returncode != 0
    return p.stderr.strip().removeprefix("error: ")


def test_bad_draw_counts_and_missing_paths_are_named(cli, tmp_path: Path) -> None:
    sc = dzlab.load(RASMC, set={"duration": 0.2})
    dist = {"plant.m2": "uniform(1.5, 2.5)"}
    for kw, want in [
        ({"draws": -1}, "draws = -1: allowed 1 ..= 1000000"),
        ({"draws": 0}, "draws = 0: allowed 1 ..= 1000000"),
        ({"draws": 1_000_001}, "draws = 1000001: allowed 1 ..= 1000000"),
        ({"draws": 2, "start": -3}, "start = -3: allowed 0 ..= 18446744073709551615"),
        ({"draws": 2, "seed": -1}, "seed = -1: allowed 0 ..= 18446744073709551615"),
    ]:
        args = {"seed": 1, **kw}
        with pytest.raises(dzlab.DzlabError) as e:
            dzlab.montecarlo(sc, dist=dist, **args)
        assert str(e.value) == want
        # The same check before any chunk is sent (no client needed to see it).
        with pytest.raises(dzlab.DzlabError) as e:
            dzlab.distributed.montecarlo(sc, client=None, dist=dist, **args)
        assert str(e.value) == want
    # A missing path is a path, `=` in it or not: the error is `dzlab run`'s, naming it.
    for missing in [tmp_path / "k=1" / "a.toml", tmp_path / "k=1" / "scenario", tmp_path / "nope.toml"]:
        want = cli_error(cli, "run", str(missing), "--out", str(tmp_path / "o"))
        assert str(missing) in want
        for source in (str(missing), missing):
            with pytest.raises(dzlab.DzlabError) as e:
                dzlab.load(source)
            assert str(e.value) == want
    # A text is still a text.
    text = Path(PD).read_text()
    assert dzlab.load(text).to_toml() == dzlab.load(PD).to_toml()


def test_run_pickles_with_its_trace_and_metrics() -> None:
    for set_ in ({"duration": 0.5}, {"duration": 1.0, "limits.max_abs_q": 0.01}):
        run = dzlab.load(PD, set=set_).run()
        again = pickle.loads(pickle.dumps(run))
        assert isinstance(again, dzlab.Run)
        assert again.columns == run.columns and len(again) == len(run)
        assert same_bits(again.array, run.array)
        for k in run.columns:
            assert same_bits(again.trace[k], run.trace[k]), k
        assert again.metrics == run.metrics
        assert (again.termination, again.message, again.name) == (run.termination, run.message, run.name)
        if run.termination == "completed":
            again.check()
        else:
            said = []
            for r in (run, again):
                with pytest.raises(dzlab.DzlabError) as e:
                    r.check()
                said.append(str(e.value))
            assert said[0] == said[1]
    with pytest.raises(dzlab.DzlabError, match="restored from a pickle"):
        again.write("unused")


def test_reproduce_is_quiet_unless_asked(capfd, tmp_path: Path) -> None:
    quick = {"duration": 1.0}
    report = dzlab.reproduce("actor-critic", out=tmp_path / "q", set=quick)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    loud = dzlab.reproduce("actor-critic", out=tmp_path / "l", set=quick, quiet=False)
    out, err = capfd.readouterr()
    assert len(out.splitlines()) >= 5, out
    assert f"outputs in {tmp_path / 'l'}" in err
    assert loud.keys() == report.keys()  # the same study (its wall times differ)


def test_scenarios_lists_the_builtins() -> None:
    names = dzlab.scenarios()
    on_disk = sorted(p.name for p in (ROOT / "scenarios").iterdir() if p.is_file())
    assert names == on_disk
    for n in names:
        sc = dzlab.builtin(n)
        assert sc.kind in ("arm", "teleop") and sc.source == (ROOT / "scenarios" / n).read_text()


# Draws of the stop box and of the payload: a small box stops the run as diverged (joint 2 starts
# 1 rad away), a negative mass makes the draw invalid, and the others complete.
MC_DIST = {"limits.max_abs_q": "uniform(0.01, 3.0)", "plant.m2": "uniform(-0.5, 2.5)"}
MC_ARGS = [a for k, v in MC_DIST.items() for a in ("--draw", f"{k}={v}")]


def test_montecarlo_names_failed_draws_and_reruns_one_exactly(cli, tmp_path: Path) -> None:
    sc = dzlab.load(PD, set={"duration": 0.5})
    mc = dzlab.montecarlo(sc, draws=12, seed=4, dist=MC_DIST)
    rows = {r["draw"]: r for r in mc.rows}
    kinds = {r["termination"] for r in rows.values()}
    assert {"completed", "diverged", "invalid"} <= kinds, kinds
    failed = mc.failed
    assert [f["draw"] for f in failed] == [d for d, r in rows.items() if r["termination"] != "completed"]
    for f in failed:
        r = rows[f["draw"]]
        assert f["termination"] == r["termination"]
        if r["termination"] == "invalid":
            assert f["why"] == r["error"]
        else:
            assert f["why"] == f"{r['termination']} after {r['metrics']['duration_s']} s simulated"
    # The draws each quantile covers: the summary's counts, and a convergence time's are the
    # draws whose joint converged.
    conv = mc.converged_draws
    for j, name in enumerate(["joint_1", "joint_2"]):
        assert conv[name] == [d for d, r in rows.items() if r["termination"] != "invalid"
                              and r["metrics"]["joints"][j]["convergence_time_s"] is not None]
        assert mc.summary["convergence"][name]["count"] == len(conv[name])
        assert mc.quantile_draws[f"convergence_time_s_{j + 1}"] == conv[name]
    for name, m in mc.summary["metrics"].items():
        assert m["count"] == len(mc.quantile_draws[name]), name
    # rerun(i) is draw i's row, and `dzlab montecarlo --start i --draws 1 --traces`'s trace.
    done = next(d for d, r in rows.items() if r["termination"] == "completed")
    stopped = next(d for d, r in rows.items() if r["termination"] == "diverged")
    again = pickle.loads(pickle.dumps(mc))  # a study from a worker reruns too
    for i in (done, stopped):
        run = again.rerun(i)
        assert run.metrics == rows[i]["metrics"] and run.termination == rows[i]["termination"]
        out = tmp_path / f"cli{i}"
        cli("montecarlo", PD, "--set", "duration=0.5", "--seed", "4", "--start", str(i), "--draws", "1",
            "--traces", "--out", str(out), *MC_ARGS, check=False)
        want = read_csv(out / f"draw_{i:06d}" / "trace.csv")
        assert run.columns == list(want)
        for k, col in want.items():
            assert same_bits(run.trace[k], col), f"draw {i}: column {k}"
    bad = next(d for d, r in rows.items() if r["termination"] == "invalid")
    with pytest.raises(dzlab.DzlabError) as e:
        mc.rerun(bad)
    assert str(e.value) == rows[bad]["error"]
    with pytest.raises(dzlab.DzlabError, match=r"draw = 12: allowed 0 \.\.= 11"):
        mc.rerun(12)


def _run_in_child(sc: dzlab.Scenario) -> dzlab.Run:
    return sc.run()


def test_a_run_comes_back_from_a_process_pool() -> None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    sc = dzlab.load(PD, set={"duration": 0.5})
    local = sc.run()
    # spawn: a fresh interpreter imports dzlab and sends the Run back pickled.
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        remote = pool.submit(_run_in_child, sc).result()
    assert remote.columns == local.columns and same_bits(remote.array, local.array)
    assert remote.metrics == local.metrics
