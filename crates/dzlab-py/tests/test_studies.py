"""Sweeps and Monte Carlo studies through Python equal the command's files; chunks of draws merge
into the whole study bit for bit; offline identification from arrays equals `dzlab identify`;
a Dask LocalCluster with 2 worker processes gives the local result bit for bit."""

from __future__ import annotations

import json
import pickle
import tomllib
from pathlib import Path

import numpy as np
import pytest

import dzlab
import dzlab.distributed
from conftest import assert_same_table, read_csv, scenario

RASMC = scenario("ffsgr_rasmc.toml")
DIST = {
    "actuator[0].dead_zone.d_plus": "uniform(9.1, 16.9)",
    "actuator[0].dead_zone.slope_plus": "normal(1.0, 0.1, 0.7, 1.3)",
    "plant.m2": "uniform(1.5, 2.5)",
}
DRAW_ARGS = [a for k, v in DIST.items() for a in ("--draw", f"{k}={v}")]


def test_sweep_equals_cli(cli, tmp_path: Path) -> None:
    vary = {"controller.estimator.k1": [0.0001, 0.01], "controller.sliding.ks": [[1.0, 1.0], [2.0, 2.0]]}
    cli("sweep", RASMC, "--out", str(tmp_path), "--set", "duration=2.0",
        "--vary", "controller.estimator.k1=0.0001,0.01",
        "--vary", "controller.sliding.ks=[1.0, 1.0],[2.0, 2.0]")  # the TOML text Python's lists become
    s = dzlab.sweep(dzlab.load(RASMC, set={"duration": 2.0}), vary=vary)
    assert len(s) == 4
    assert_same_table(s.table, read_csv(tmp_path / "sweep.csv", strings=("termination", "controller.sliding.ks")))
    assert s.to_csv() == (tmp_path / "sweep.csv").read_text()
    assert s.rows == json.loads((tmp_path / "sweep.json").read_text())
    assert s.table["controller.estimator.k1"].dtype == np.float64


def test_montecarlo_equals_cli(cli, tmp_path: Path) -> None:
    out = tmp_path / "cli"
    cli("montecarlo", RASMC, "--set", "duration=1.0", "--draws", "6", "--seed", "7", "--out", str(out), *DRAW_ARGS)
    mc = dzlab.montecarlo(dzlab.load(RASMC, set={"duration": 1.0}), draws=6, seed=7, dist=DIST)
    assert_same_table(mc.table, read_csv(out / "montecarlo.csv"))
    assert mc.summary == json.loads((out / "summary.json").read_text())
    assert mc.rows == json.loads((out / "montecarlo.json").read_text())["rows"]
    py = tmp_path / "py"
    mc.write(py)
    for f in ("montecarlo.csv", "montecarlo.json", "summary.json"):
        assert (py / f).read_bytes() == (out / f).read_bytes(), f
    text = mc.summary_text()
    assert "convergence joint_1" in text and "95 % Wilson interval" in text


def test_montecarlo_batched_equals_one_by_one() -> None:
    # Nine draws: two groups of four in the batched loop and one draw on its own.
    sc = dzlab.load(RASMC, set={"duration": 0.5})
    batched = dzlab.montecarlo(sc, draws=9, seed=5, dist=DIST)
    single = dzlab.montecarlo(sc, draws=9, seed=5, dist=DIST, batch=False)
    assert batched.to_csv() == single.to_csv()
    assert batched.rows == single.rows and batched.summary == single.summary


def test_montecarlo_chunks_merge_into_the_whole_study() -> None:
    sc = dzlab.load(RASMC, set={"duration": 0.5})
    whole = dzlab.montecarlo(sc, draws=7, seed=3, dist=DIST)
    parts = [dzlab.montecarlo(sc, draws=n, seed=3, dist=DIST, start=k) for k, n in dzlab.distributed.chunks(0, 7, 3)]
    merged = dzlab.merge_montecarlo(list(reversed(parts)))
    assert merged.to_csv() == whole.to_csv()
    assert merged.summary == whole.summary and merged.rows == whole.rows
    # A study survives pickling (how Dask moves it) unchanged.
    again = pickle.loads(pickle.dumps(whole))
    assert again.to_csv() == whole.to_csv() and again.summary == whole.summary
    with pytest.raises(dzlab.DzlabError, match="consecutive"):
        dzlab.merge_montecarlo([parts[0], parts[2]])


def test_identify_from_arrays_equals_cli(cli, tmp_path: Path) -> None:
    stage1 = scenario("teleop_stage1.toml")
    cli("run", stage1, "--out", str(tmp_path / "run"), "--no-plots")
    log = tmp_path / "run" / "trace.csv"
    cli("identify", "--log", str(log), "--out", str(tmp_path / "cli.toml"))
    tr = read_csv(log)
    u = np.column_stack([tr["m_u_1"], tr["m_u_2"]])
    q = np.column_stack([tr["m_qmeas_1"], tr["m_qmeas_2"]])
    r = dzlab.identify(tr["t"], u, q, out=tmp_path / "py.toml")
    want = tomllib.loads((tmp_path / "cli.toml").read_text())
    got = tomllib.loads((tmp_path / "py.toml").read_text())
    want.pop("source"), got.pop("source")
    assert got == want
    assert len(r["joints"]) == 2 and r["period"] > 0
    for j, e in enumerate(r["joints"]):
        assert e["slope_plus"] == want["master"][j]["slope_plus"]
        assert e["status"] == ["identified", "identified"]
        assert e["identified"] == [True, True]
        assert all(h <= 2.0 for h in e["half_width_percent"]) and all(s >= 0.0 for s in e["saturated_percent"])
        assert all(x.startswith("identified (95 %") for x in e["reason"])
    assert r["unidentified"] == []
    with pytest.raises(dzlab.DzlabError, match="does not increase"):
        dzlab.identify(tr["t"][::-1].copy(), u, q)
    # Commands never negative: the negative directions are never excited, an error unless
    # allow_partial, as `dzlab identify` exits 1 unless --allow-partial.
    up = np.abs(u)
    with pytest.raises(dzlab.DzlabError, match="master joint 1 negative: not excited"):
        dzlab.identify(tr["t"], up, q)
    r = dzlab.identify(tr["t"], up, q, allow_partial=True, out=tmp_path / "partial.toml")
    assert "master joint 2 negative: not excited" in r["unidentified"]
    assert "unidentified" in tomllib.loads((tmp_path / "partial.toml").read_text())


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("dask.distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_dask_montecarlo_is_the_local_study_bit_for_bit(client) -> None:
    sc = dzlab.load(RASMC, set={"duration": 1.0})
    local = dzlab.montecarlo(sc, draws=10, seed=11, dist=DIST)
    remote = dzlab.distributed.montecarlo(sc, draws=10, seed=11, dist=DIST, client=client, chunk=3)
    assert len(client.scheduler_info()["workers"]) == 2
    assert remote.to_csv() == local.to_csv()
    assert remote.summary == local.summary
    assert remote.rows == local.rows
    assert_same_table(remote.table, local.table)


def test_dask_sweep_is_the_local_sweep(client) -> None:
    sc = dzlab.load(RASMC, set={"duration": 1.0})
    vary = {"controller.estimator.k1": [0.0001, 0.001, 0.01], "plant.m2": [1.5, 2.5]}
    local = dzlab.sweep(sc, vary)
    remote = dzlab.distributed.sweep(sc, vary, client=client, chunk=4)
    assert remote.to_csv() == local.to_csv()
    assert remote.rows == local.rows


def test_dask_errors_are_the_cli_errors(client) -> None:
    sc = dzlab.load(RASMC, set={"duration": 0.2})
    with pytest.raises(dzlab.DzlabError) as local:
        dzlab.montecarlo(sc, draws=2, seed=1, dist={"plant.m2": "uniform(2, 1)"})
    with pytest.raises(dzlab.DzlabError) as remote:
        dzlab.distributed.montecarlo(sc, draws=2, seed=1, dist={"plant.m2": "uniform(2, 1)"}, client=client)
    assert str(remote.value) == str(local.value)


def test_a_run_comes_back_from_a_dask_worker(client) -> None:
    # The Run is pickled on the worker and restored here: the same trace and metrics.
    sc = dzlab.load(scenario("ffsgr_pd.toml"), set={"duration": 0.5})
    local = sc.run()
    remote = client.submit(lambda s: s.run(), sc, pure=False).result()
    assert isinstance(remote, dzlab.Run) and remote.columns == local.columns
    assert np.array_equal(remote.array.view(np.uint64), local.array.view(np.uint64))
    assert remote.metrics == local.metrics and remote.termination == local.termination
