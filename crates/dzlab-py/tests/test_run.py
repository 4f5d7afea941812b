"""A run through Python equals `dzlab run`'s files bit for bit; loading from a dict or a TOML text;
errors are `DzlabError`s with the command's one-line message; the GIL is released."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import dzlab
from conftest import read_csv, same_bits, scenario


@pytest.mark.parametrize(
    "name,set_",
    [
        ("ffsgr_rasmc.toml", {}),
        ("ffsgr_rasmc.toml", {"controller.precision": "f32", "duration": 5.0}),
        ("ffsgr_smc.toml", {"controller.sliding.ks": [2.0, 2.0], "duration": 5.0}),
        ("ac_pd_small.toml", {}),
        ("teleop_stage2.toml", {"duration": 2.0}),
    ],
)
def test_run_equals_cli_trace_and_metrics(cli, tmp_path: Path, name: str, set_: dict) -> None:
    path = scenario(name)
    sets = [a for k, v in set_.items() for a in ("--set", f"{k}={json.dumps(v).replace(' ', '')}")]
    cli("run", path, "--out", str(tmp_path), "--no-plots", *sets)
    run = dzlab.load(path, set=set_).run()
    want = read_csv(tmp_path / "trace.csv")
    assert run.columns == list(want)
    assert list(run.trace) == list(want)
    for k, col in want.items():
        assert run.trace[k].dtype == np.float64
        assert same_bits(run.trace[k], col), f"{name}: column {k} differs from dzlab run's trace.csv"
    assert run.metrics == json.loads((tmp_path / "metrics.json").read_text())
    assert run.termination == "completed"
    assert len(run) == len(want["t"]) and run.array.shape == (len(want["t"]), len(want))
    # The columns are views of the one buffer the engine recorded into (no copy).
    assert all(np.shares_memory(run.trace[k], run.array) for k in want)
    # Run.write writes the same files as the command.
    out = tmp_path / "py"
    run.write(out)
    for f in ("trace.csv", "metrics.json", "scenario.resolved.toml"):
        assert (out / f).read_bytes() == (tmp_path / f).read_bytes(), f


def test_dict_text_and_builtin_load_the_same_scenario() -> None:
    path = scenario("ffsgr_pd.toml")
    import tomllib

    text = Path(path).read_text()
    a = dzlab.load(path, set={"duration": 1.0}).run()
    b = dzlab.load(tomllib.loads(text), set={"duration": 1.0}).run()
    c = dzlab.loads(text, set=["duration=1.0"]).run()
    d = dzlab.builtin("ffsgr_pd.toml", set={"duration": 1.0}).run()
    for other in (b, c, d):
        for k in a.columns:
            assert same_bits(a.trace[k], other.trace[k]), k
        assert a.metrics == other.metrics
    sc = dzlab.load(path)
    assert sc.kind == "arm" and sc.name and "ffsgr_pd.toml" in sc.path
    assert "duration = 1.0" in sc.with_set({"duration": 1.0}).to_toml()


def cli_error(cli, *args: str) -> str:
    p = cli(*args, check=False)
    assert p.returncode != 0
    line = p.stderr.strip()
    assert line.startswith("error: ") and "\n" not in line, p.stderr
    return line[len("error: "):]


def test_errors_are_dzlab_errors_with_the_cli_text(cli, tmp_path: Path) -> None:
    path = scenario("ffsgr_rasmc.toml")
    cases = [
        ({"plant.m2": -1.0}, ["--set", "plant.m2=-1.0"]),
        ({"actuator[0].dead_zone.d_plus": -20.0}, ["--set", "actuator[0].dead_zone.d_plus=-20.0"]),
        ({"controller.sliding.kg": [-1, 30]}, ["--set", "controller.sliding.kg=[-1,30]"]),
    ]
    for set_, args in cases:
        want = cli_error(cli, "run", path, "--out", str(tmp_path / "x"), "--no-plots", *args)
        with pytest.raises(dzlab.DzlabError) as e:
            dzlab.load(path, set=set_)
        assert str(e.value) == want
        assert isinstance(e.value, ValueError)
    missing = str(tmp_path / "nope.toml")
    want = cli_error(cli, "run", missing, "--out", str(tmp_path / "y"))
    with pytest.raises(dzlab.DzlabError) as e:
        dzlab.load(missing)
    assert str(e.value) == want
    want = cli_error(cli, "reproduce", "nope", "--out", str(tmp_path / "z"))
    with pytest.raises(dzlab.DzlabError) as e:
        dzlab.reproduce("nope", out=tmp_path / "z")
    assert str(e.value) == want
    sc = dzlab.load(path, set={"duration": 0.2})
    want = cli_error(
        cli, "montecarlo", path, "--set", "duration=0.2", "--draws", "2", "--seed", "1",
        "--out", str(tmp_path / "m"), "--draw", "plant.m2=normal(1, -0.1)",
    )
    with pytest.raises(dzlab.DzlabError) as e:
        dzlab.montecarlo(sc, draws=2, seed=1, dist={"plant.m2": "normal(1, -0.1)"})
    assert str(e.value) == want


def test_a_diverging_run_is_a_result_and_check_raises(cli, tmp_path: Path) -> None:
    path = scenario("ffsgr_pd.toml")
    # As the CLI test: joint 2 starts 1 rad away; a 0.01 rad box is left within the first periods.
    p = cli("run", path, "--out", str(tmp_path), "--no-plots", "--set", "duration=1.0",
            "--set", "limits.max_abs_q=0.01", check=False)
    assert p.returncode != 0
    run = dzlab.load(path, set={"duration": 1.0, "limits.max_abs_q": 0.01}).run()
    assert run.termination == "diverged"
    want = read_csv(tmp_path / "trace.csv")
    for k in want:
        assert same_bits(run.trace[k], want[k]), k
    assert run.metrics == json.loads((tmp_path / "metrics.json").read_text())
    with pytest.raises(dzlab.DzlabError) as e:
        run.check()
    # The CLI's line adds where it kept the trace.
    assert p.stderr.strip().startswith("error: " + str(e.value) + " (trace kept in ")


def test_runs_release_the_gil() -> None:
    sc = dzlab.load(scenario("ffsgr_rasmc.toml"), set={"duration": 100.0})  # ~25 ms quiet
    stamps: list = []
    stop = threading.Event()

    def tick() -> None:
        while not stop.is_set():
            stamps.append(time.perf_counter())
            time.sleep(0.0005)

    th = threading.Thread(target=tick)
    th.start()
    time.sleep(0.01)
    t0 = time.perf_counter()
    sc.run()
    t1 = time.perf_counter()
    stop.set()
    th.join()
    inside = [s for s in stamps if t0 < s < t1]
    # With the GIL held for the whole run, the other thread could not append anything while it ran.
    assert len(inside) >= 3, f"{len(inside)} ticks during a {1e3 * (t1 - t0):.0f} ms run"


def test_to_pandas() -> None:
    pd = pytest.importorskip("pandas")
    run = dzlab.load(scenario("ffsgr_pd.toml"), set={"duration": 0.5}).run()
    df = run.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == run.columns
    assert same_bits(df["q_1"].to_numpy(), run.trace["q_1"])
