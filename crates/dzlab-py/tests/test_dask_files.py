"""Dask on a real cluster: a task carries the scenario's text and the files it reads, so workers in
another folder (without the files) give the local result; the scheduler needs no dzlab; a worker
without dzlab answers with an error that names it and the cause."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import dzlab
import dzlab.distributed
from conftest import ROOT, scenario

distributed = pytest.importorskip("dask.distributed")


def chain_case(base: Path) -> str:
    """`base/scen/iiwa.toml`: the iiwa chain of `../models/iiwa14_class.urdf` following a
    `../data/ref.csv` table reference. Returns its path relative to `base`."""
    (base / "scen").mkdir(parents=True)
    (base / "models").mkdir()
    (base / "data").mkdir()
    (base / "models" / "iiwa14_class.urdf").write_bytes((ROOT / "models" / "iiwa14_class.urdf").read_bytes())
    t = [0.01 * i for i in range(50)]
    cols = [f"j{j}" for j in range(7)]
    rows = ["time," + ",".join(cols)] + [
        f"{x!r}," + ",".join(repr(0.2 + 0.3 * math.sin((1 + 0.1 * j) * x)) for j in range(7)) for x in t
    ]
    (base / "data" / "ref.csv").write_text("\n".join(rows) + "\n")
    text = Path(scenario("iiwa_pd.toml")).read_text()
    a, b = text.index("[[reference]]"), text.index("[initial]")
    table = f'[reference]\nkind = "table"\nfile = "../data/ref.csv"\ntime = "time"\ncolumns = {cols!r}\n\n'.replace("'", '"')
    text = (text[:a] + table + text[b:]).replace("duration = 20.0", "duration = 0.3")
    assert 'file = "../models/iiwa14_class.urdf"' in text
    (base / "scen" / "iiwa.toml").write_text(text)
    return "scen/iiwa.toml"


def test_workers_without_the_files_give_the_local_result(tmp_path: Path, monkeypatch) -> None:
    here, away = tmp_path / "client", tmp_path / "workers"
    here.mkdir()
    away.mkdir()
    rel = chain_case(here)
    # The workers start in another folder: neither the scenario nor its files are there.
    monkeypatch.chdir(away)
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    monkeypatch.chdir(here)
    try:
        with distributed.Client(cluster) as client:
            cwd = client.run(os.getcwd)
            assert len(cwd) == 2 and all(Path(c) == away for c in cwd.values()), cwd
            assert not any(client.run(os.path.exists, rel).values())
            sc = dzlab.load(rel)  # a relative path: the client's folder
            files = dict(dzlab._dzlab._files(sc))
            assert set(files) == {"scen/../models/iiwa14_class.urdf", "scen/../data/ref.csv"}, set(files)
            vary = {"controller.pd.kp": [[300.0, 300.0, 150.0, 150.0, 50.0, 30.0, 10.0], [200.0] * 7], "duration": [0.2, 0.3]}
            local = dzlab.sweep(sc, vary)
            remote = dzlab.distributed.sweep(sc, vary, client=client, chunk=1)
            assert remote.to_csv() == local.to_csv() and remote.rows == local.rows
            dist = {"controller.pd.kd[0]": "uniform(20, 40)"}
            local_mc = dzlab.montecarlo(sc, draws=4, seed=5, dist=dist)
            remote_mc = dzlab.distributed.montecarlo(sc, draws=4, seed=5, dist=dist, client=client, chunk=1)
            assert remote_mc.to_csv() == local_mc.to_csv() and remote_mc.summary == local_mc.summary
            assert all(r["termination"] == "completed" for r in local_mc.rows), local_mc.rows
            # A draw that fails names the client's file, as the local one does.
            dist = {"duration": "uniform(0.6, 0.7)"}
            local_e = dzlab.montecarlo(sc, draws=1, seed=1, dist=dist)
            remote_e = dzlab.distributed.montecarlo(sc, draws=1, seed=1, dist=dist, client=client)
            assert remote_e.to_csv() == local_e.to_csv() and ",scen/iiwa.toml: " in local_e.to_csv()
    finally:
        cluster.close()


# dzlab made unimportable in a process (as on a machine without the wheel), then a dask CLI.
NO_DZLAB = textwrap.dedent(
    """
    import importlib.abc, sys
    class NoDzlab(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "dzlab" or name.startswith("dzlab."):
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
    sys.meta_path.insert(0, NoDzlab())
    """
)


def dask_cli(kind: str, args: list, cwd: Path, dzlab_ok: bool) -> subprocess.Popen:
    code = ("" if dzlab_ok else NO_DZLAB) + f"from distributed.cli.dask_{kind} import main\nmain()\n"
    return subprocess.Popen([sys.executable, "-c", code, *args], cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def test_a_scheduler_without_dzlab_and_a_worker_without_dzlab(tmp_path: Path) -> None:
    sched_file = tmp_path / "scheduler.json"
    procs = [dask_cli("scheduler", ["--scheduler-file", str(sched_file), "--port", "0", "--no-dashboard"],
                      tmp_path, dzlab_ok=False)]
    worker = ["--scheduler-file", str(sched_file), "--nthreads", "1", "--no-nanny", "--no-dashboard"]
    try:
        deadline = time.time() + 60
        while not sched_file.exists():
            assert time.time() < deadline and procs[0].poll() is None, "the scheduler did not start"
            time.sleep(0.1)
        with distributed.Client(scheduler_file=str(sched_file), timeout=60) as client:
            procs.append(dask_cli("worker", worker, tmp_path, dzlab_ok=True))
            client.wait_for_workers(1, timeout=60)
            sc = dzlab.load(scenario("ffsgr_rasmc.toml"), set={"duration": 0.3})
            dist = {"plant.m2": "uniform(1.5, 2.5)"}
            remote = dzlab.distributed.montecarlo(sc, draws=3, seed=2, dist=dist, client=client, chunk=2)
            assert remote.to_csv() == dzlab.montecarlo(sc, draws=3, seed=2, dist=dist).to_csv()
            # Now only a worker without dzlab.
            good = set(client.scheduler_info()["workers"])
            client.retire_workers(list(good), close_workers=True)
            try:
                procs[1].wait(timeout=60)
            except subprocess.TimeoutExpired:
                # A retired worker without a nanny does not always exit on a loaded machine (seen
                # once in CI): what follows needs it gone, not its own exit, so stop it.
                procs[1].terminate()
                procs[1].wait(timeout=20)
            procs.append(dask_cli("worker", worker, tmp_path, dzlab_ok=False))
            client.wait_for_workers(1, timeout=60)
            [bad] = set(client.scheduler_info()["workers"]) - good
            with pytest.raises(Exception) as e:
                dzlab.distributed.montecarlo(sc, draws=2, seed=2, dist=dist, client=client)
            text = str(e.value)
            print("\n" + text)
            assert text == (f"dask worker {bad}: cannot import dzlab (No module named 'dzlab'): "
                            "install the dzlab wheel on every worker"), text
            assert re.match(r"dask worker tcp://", text)
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
