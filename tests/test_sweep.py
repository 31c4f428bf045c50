"""Sweeps: equal to single runs, resumable after SIGKILL, the same through Dask, robust to bad runs."""

import logging
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import adaptcomp as ac
from adaptcomp.errors import InputError
from adaptcomp.files.scenario import load, packaged
from adaptcomp.kernel.metrics import metric_names
from adaptcomp.sweep import Progress, SweepError, load_spec, sweep

METRICS = metric_names(2, 3)  # every declared metric of the case study
MC = {
    "plant.theta[0]": {"distribution": "uniform", "low": 0.15, "high": 0.45},
    "plant.theta[1]": {"distribution": "log-uniform", "low": 0.05, "high": 0.2},
    "plant.x0[0]": {"distribution": "normal", "mean": 0.5, "std": 0.3},
}


def test_a_sweep_of_150_runs_equals_150_simulate_calls():
    """100 points; the proposed law runs all, Huang the 50 that differ in the axes that concern it."""
    axes = {**MC, "laws.proposed.gamma": [30.0, 120.0], "control.gains[1]": [4.0, 6.0]}
    df = sweep("yoo-yang-2005", axes, laws=["Huang", "proposed"], runs=25, metrics=METRICS, chunk_size=17)
    assert len(df) == 150 and (df["status"] == "ok").all()
    assert df["run"].is_monotonic_increasing and df["run"].is_unique
    huang = df[df["law"] == "Huang"]
    assert len(huang) == 50 and huang["laws.proposed.gamma"].isna().all()  # another law's setting: not its own
    assert not huang.duplicated(subset=["plant.theta[0]", "plant.theta[1]", "plant.x0[0]", "control.gains[1]"]).any()
    sc = load(packaged("yoo-yang-2005"))
    for _, row in df.iterrows():
        law = (
            ac.laws.Huang(q="1")
            if row["law"] == "Huang"
            else ac.laws.SpeedGradient(gamma=row["laws.proposed.gamma"], gamma_p=1.0)
        )
        plant = sc.plant.with_theta([row["plant.theta[0]"], row["plant.theta[1]"], 0.3])
        control = ac.LinearizingControl(gains=[10.0, row["control.gains[1]"]])
        res = ac.simulate(plant, control, law, sc.reference, x0=[row["plant.x0[0]"], 0.0], t_end=10, dt=1e-3)
        m = res.metrics(**sc.metrics)
        for k in METRICS:
            a, b = m[k], row[k]
            assert a == b or abs(a - b) <= 1e-12 * max(1.0, abs(a)), (row["run"], k, a, b)


def test_grid_and_samples_are_crossed_with_common_random_numbers():
    df = sweep(
        "yoo-yang-2005",
        {
            "plant.theta[0]": {"distribution": "uniform", "low": 0.1, "high": 0.5, "seed": 7},
            "laws.proposed.gamma": [12.0, 120.0],
        },
        laws=["proposed"],
        runs=5,
        metrics=["iae_e1"],
    )
    assert len(df) == 10
    a = df[df["laws.proposed.gamma"] == 12.0]["plant.theta[0]"].to_numpy()
    b = df[df["laws.proposed.gamma"] == 120.0]["plant.theta[0]"].to_numpy()
    assert np.array_equal(a, b)  # the same 5 samples at each grid point
    assert np.array_equal(a, np.random.default_rng(7).uniform(0.1, 0.5, 5))


def test_diverging_and_rejected_runs_are_marked_and_the_others_finish():
    # gains[0] = -1 makes A unstable (rejected: no P exists); Gamma = 1e7 makes RK4 at 1 ms blow up (diverged)
    df = sweep(
        "yoo-yang-2005",
        {"control.gains[0]": [10.0, -1.0], "laws.proposed.gamma": [120.0, 1e7]},
        laws=["proposed"],
        metrics=["iae_e1", "theta_tilde_final_norm"],
    )
    st = dict(zip(zip(df["control.gains[0]"], df["laws.proposed.gamma"]), df["status"]))
    assert st[(10.0, 120.0)] == "ok"
    assert st[(-1.0, 120.0)].startswith("rejected: gains [-1.0, 5.0] do not make A Hurwitz")
    assert st[(-1.0, 1e7)].startswith("rejected: ")
    assert st[(10.0, 1e7)].startswith("diverged at t = ")
    ok = df[df["status"] == "ok"]
    assert len(ok) == 1 and np.isfinite(ok["iae_e1"]).all()
    assert df[df["status"] != "ok"]["iae_e1"].isna().all()


SCRIPT = textwrap.dedent("""
    import sys
    from adaptcomp.sweep import sweep
    axes = {"plant.theta[0]": {"distribution": "uniform", "low": 0.15, "high": 0.45},
            "plant.x0[0]": {"distribution": "normal", "mean": 0.5, "std": 0.3}}
    sweep("coulomb-servo", axes, laws=["Huang", "Liao-Chien"], runs=300, chunk_size=20, out=sys.argv[1],
          progress=False)
""")


def test_kill_and_resume_gives_the_uninterrupted_table(tmp_path):
    out = tmp_path / "killed"
    env = {**os.environ, "ADAPTCOMP_SWEEP_THROTTLE": "0.15"}
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, str(out)], env=env)
    chunks = out / "chunks"
    deadline = time.time() + 120
    while time.time() < deadline:
        if chunks.exists() and len(list(chunks.glob("L*.parquet"))) >= 4:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    done_at_kill = len(list(chunks.glob("L*.parquet")))
    assert 4 <= done_at_kill < 30  # killed part-way (30 chunks in all)
    assert not (out / "results.parquet").exists()
    # run it again: it continues, then the table equals an uninterrupted run's
    subprocess.run([sys.executable, "-c", SCRIPT, str(out)], check=True)
    resumed = pd.read_parquet(out / "results.parquet")
    subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path / "clean")], check=True)
    clean = pd.read_parquet(tmp_path / "clean" / "results.parquet")
    assert len(resumed) == 600 and resumed["run"].is_unique and resumed["run"].tolist() == list(range(600))
    pd.testing.assert_frame_equal(resumed, clean)
    csv = pd.read_csv(out / "results.csv", float_precision="round_trip")
    assert len(csv) == 600


def test_a_store_refuses_another_sweep(tmp_path):
    sweep("coulomb-servo", {"plant.theta[0]": [0.2, 0.3]}, laws=["Huang"], out=tmp_path, progress=False)
    with pytest.raises(InputError, match="holds another sweep"):
        sweep("coulomb-servo", {"plant.theta[0]": [0.2, 0.4]}, laws=["Huang"], out=tmp_path, progress=False)


def test_the_same_sweep_through_a_dask_cluster(tmp_path):
    distributed = pytest.importorskip("distributed", reason="the optional extra adaptcomp[dask] is not installed")
    axes = {"plant.theta[0]": {"distribution": "uniform", "low": 0.15, "high": 0.45}, "control.gains[0]": [8.0, 12.0]}
    local = sweep("coulomb-servo", axes, laws=["Huang", "proposed (sg)"], runs=30, chunk_size=16)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.ERROR
    ) as cluster:
        remote = sweep(
            "coulomb-servo",
            axes,
            laws=["Huang", "proposed (sg)"],
            runs=30,
            chunk_size=16,
            scheduler=cluster.scheduler_address,
            out=tmp_path / "dask",
            progress=False,
        )
    pd.testing.assert_frame_equal(local, remote)
    assert (tmp_path / "dask" / "results.parquet").exists()


def test_the_sweep_command_starts_a_local_dask_cluster_of_its_workers_in_chunks_of_its_size(tmp_path):
    pytest.importorskip("distributed", reason="the optional extra adaptcomp[dask] is not installed")
    from adaptcomp.cli import main

    f = tmp_path / "s.toml"
    f.write_text(f'base = "{packaged("coulomb-servo")}"\nlaws = ["Huang"]\nruns = 20\nchunk_size = 1024\n'
                 'metrics = ["iae_e1"]\nfigures = false\n[axes]\n'
                 '"plant.x0[0]" = {distribution = "uniform", low = 0, high = 1}\n')  # fmt: skip
    out = tmp_path / "o"
    assert main(["sweep", str(f), "--out", str(out), "--workers", "2", "--chunk-size", "8"]) == 0
    assert len(list((out / "chunks").glob("*.parquet"))) == 3  # 20 runs in chunks of 8, not one of 1024
    local = sweep("coulomb-servo", {"plant.x0[0]": {"distribution": "uniform", "low": 0, "high": 1}},
                  laws=["Huang"], runs=20, metrics=["iae_e1"])  # fmt: skip
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"), local)


@pytest.mark.parametrize(("argv", "says"), [
    (["--workers", "0"], "--workers must be an integer from 1 to 1024, got 0"),
    (["--chunk-size", "0"], "--chunk-size must be an integer from 1 to 1000000000, got 0"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:9"], "--workers starts a local Dask cluster and --scheduler"),
])  # fmt: skip
def test_the_sweep_command_refuses_bad_workers_and_chunk_sizes(tmp_path, capsys, argv, says):
    from adaptcomp.cli import main

    f = tmp_path / "s.toml"
    f.write_text(f'base = "{packaged("coulomb-servo")}"\nlaws = ["Huang"]\n[axes]\n"plant.x0[0]" = [0.5]\n')
    assert main(["sweep", str(f), "--out", str(tmp_path / "o"), *argv]) == 2
    assert says in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("workers", "scheduler", "says"), [
    (True, None, "workers must be an integer from 1 to 1024"), (0, None, "workers must be an integer"),
    (2, "tcp://127.0.0.1:9", "workers starts a local Dask cluster and scheduler names a running one")])  # fmt: skip
def test_sweep_refuses_bad_workers_by_name(workers, scheduler, says):
    with pytest.raises(InputError, match=says) as info:
        sweep("coulomb-servo", {"plant.theta[0]": [0.3]}, laws=["Huang"], workers=workers, scheduler=scheduler)
    assert info.value.field == "workers"


def test_a_worker_lost_mid_chunk_has_its_chunk_redone(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed", reason="the optional extra adaptcomp[dask] is not installed")
    marker = tmp_path / "worker-died"
    monkeypatch.setenv("ADAPTCOMP_TEST_KILL_WORKER", str(marker))  # the worker running chunk 1 exits
    axes = {"plant.theta[0]": {"distribution": "uniform", "low": 0.15, "high": 0.45}}
    local = sweep("coulomb-servo", axes, laws=["Huang"], runs=48, chunk_size=16)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.CRITICAL
    ) as cluster:
        remote = sweep(
            "coulomb-servo", axes, laws=["Huang"], runs=48, chunk_size=16, scheduler=cluster.scheduler_address
        )
    assert marker.exists()  # a worker did die, mid-chunk
    pd.testing.assert_frame_equal(local, remote)


def test_an_unreachable_scheduler_is_a_clear_error(monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setenv("ADAPTCOMP_DASK_TIMEOUT", "1.5")  # the wait for the scheduler (default 20 s)
    t0 = time.perf_counter()
    with pytest.raises(InputError, match="cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'"):
        sweep("coulomb-servo", {"plant.theta[0]": [0.3]}, laws=["Huang"], scheduler="tcp://127.0.0.1:9")
    assert time.perf_counter() - t0 < 15  # it gave up after its timeout, not dask's default
    monkeypatch.setenv("ADAPTCOMP_DASK_TIMEOUT", "soon")
    with pytest.raises(InputError, match="ADAPTCOMP_DASK_TIMEOUT = 'soon' must be a number of seconds > 0"):
        sweep("coulomb-servo", {"plant.theta[0]": [0.3]}, laws=["Huang"], scheduler="tcp://127.0.0.1:9")


@pytest.mark.parametrize(
    "axes, needle",
    [
        ({"plant.mass": [1]}, "not a path that can vary"),
        ({"plant.theta[5]": [1]}, "index 5 is out of range: plant.theta has 3 values"),
        ({"plant.theta[3]": [1]}, "index 3 is out of range: plant.theta has 3 values"),
        ({"plant.x0[2]": [1]}, "index 2 is out of range: plant.x0 has 2 values"),
        ({"control.gains[2]": [1]}, "index 2 is out of range: the plant has order 2"),
        ({"plant.constants.a": [1]}, "the plant has no constant 'a' (its constants: none)"),
        ({"reference.constants.w": [1]}, "the reference has no constant 'w' (its constants: none)"),
        ({"laws[3].gamma": [1]}, "laws[3] does not exist: the base has 3 laws"),
        ({"laws.nobody.gamma": [1]}, "no law labelled 'nobody'"),
        ({"laws.proposed.gama": [1]}, "law 'proposed' has no setting 'gama'"),
        (
            {"plant.theta[0]": {"distribution": "cauchy"}},
            "distribution must be one of uniform, normal, log-uniform, integers, got 'cauchy'",
        ),
        ({"plant.theta[0]": {"distribution": "uniform", "low": 1, "high": 0}}, "high must be > low"),
        ({"plant.theta[0]": {"distribution": "log-uniform", "low": 0, "high": 1}}, "needs low > 0"),
        ({"plant.theta[0]": []}, "an empty list"),
        ({"control.poles[0]": [1]}, "the base scenario gives control.gains"),
    ],
)
def test_bad_axes(axes, needle):
    with pytest.raises(InputError, match=re.escape(needle)):
        sweep("yoo-yang-2005", axes, runs=2)


def test_bad_spec_file_exits_2_naming_the_key(tmp_path, capsys):
    from adaptcomp.cli import main

    f = tmp_path / "s.toml"
    f.write_text('base = "yoo-yang-2005"\nrunz = 3\n[axes]\n"plant.theta[0]" = [0.3]\n')
    assert main(["sweep", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "runz: unknown key" in capsys.readouterr().err and not (tmp_path / "o").exists()
    f.write_text(
        'base = "yoo-yang-2005"\n[axes]\n"plant.theta[0]" = {distribution = "normal", mean = 0.3, std = 0.1}\n'
    )
    assert main(["sweep", str(f), "--out", str(tmp_path / "o")]) == 2
    assert f"{f}: runs: missing" in capsys.readouterr().err


def test_the_shipped_example_specs_are_valid():

    root = Path(__file__).resolve().parents[1] / "examples" / "sweeps"
    for f in sorted(root.glob("*.toml")):
        spec = load_spec(f)
        assert spec["plan"].n_runs > 0


def test_the_sweep_command_writes_table_and_figures(tmp_path, capsys):
    from adaptcomp.cli import main

    f = tmp_path / "s.toml"
    f.write_text(
        f'base = "{packaged("coulomb-servo")}"\nlaws = ["Huang", "Liao-Chien"]\nruns = 8\n'
        'metrics = ["iae_e1", "theta_tilde_final_norm"]\n[axes]\n"control.gains[0]" = [5.0, 10.0]\n'
        '"control.gains[1]" = [2.5, 5.0]\n"plant.x0[0]" = {distribution = "uniform", low = 0, high = 1}\n'
    )
    out = tmp_path / "o"
    assert main(["sweep", str(f), "--out", str(out)]) == 0
    df = pd.read_parquet(out / "results.parquet")
    assert len(df) == 2 * 2 * 8 * 2 and set(df["status"]) == {"ok"}
    assert list(df.columns[:4]) == ["run", "point", "law", "law_name"]
    for name in ("sweep_control_gains_0.png", "sweep_plant_x0_0.png", "sweep_heatmap_iae_e1.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    err = capsys.readouterr().err
    assert "sweep: 64/64 runs (100 %)" in err and "runs/s" in err  # plain log lines off a terminal


def test_progress_log_lines_when_not_a_terminal():
    import io

    s = io.StringIO()
    p = Progress(100, 20, stream=s, every=0.0)
    p.update(30)
    p.update(50)
    lines = s.getvalue().splitlines()
    assert lines[0] == "sweep: 20/100 runs done before this start"
    assert lines[1].startswith("sweep: 50/100 runs (50 %), ") and "runs/s, about" in lines[1]
    assert lines[-1].startswith("sweep: 100/100 runs (100 %)")


def test_trace_keeps_a_decimated_trajectory():
    df = sweep("coulomb-servo", {"plant.theta[0]": [0.2, 0.4]}, laws=["Huang"], trace_every=1000)
    tr = df.attrs["trace"]["Huang"]
    assert tr["data"].shape == (2, 11, len(tr["columns"]))
    sc = load(packaged("coulomb-servo"))
    res = ac.simulate(
        sc.plant.with_theta([0.4]),
        sc.control,
        ac.laws.Huang(),
        sc.reference,
        x0=sc.x0,
        t_end=10,
        dt=1e-3,
        record_every=1000,
    )
    col = tr["columns"].index("e1")
    assert np.allclose(tr["data"][1, :, col], res.e[:, 0], rtol=0, atol=1e-12)


def test_unseeded_axes_draw_from_streams_of_their_own():
    same = {"distribution": "uniform", "low": 0.1, "high": 0.5}
    df = sweep(
        "yoo-yang-2005",
        {"plant.theta[0]": same, "plant.theta[1]": same, "plant.x0[0]": same},
        laws=["proposed"],
        runs=40,
        seed=3,
        metrics=["iae_e1"],
    )
    cols = [df[c].to_numpy() for c in ("plant.theta[0]", "plant.theta[1]", "plant.x0[0]")]
    for pos, col in enumerate(cols):  # the stream of an axis: [seed, its position]
        assert np.array_equal(col, np.random.default_rng([3, pos]).uniform(0.1, 0.5, 40))
    corr = np.corrcoef(cols)
    assert np.all(np.abs(corr[np.triu_indices(3, 1)]) < 0.5)  # independent, not the same draws


def test_resume_redoes_exactly_a_deleted_middle_chunk(tmp_path):
    axes = {"plant.theta[0]": {"distribution": "uniform", "low": 0.15, "high": 0.45}}
    kw = dict(laws=["Huang"], runs=60, chunk_size=10, progress=False, metrics=["iae_e1", "theta_tilde_final_norm"])
    full = sweep("coulomb-servo", axes, out=tmp_path, **kw)
    chunks = sorted((tmp_path / "chunks").glob("L*.parquet"))
    assert len(chunks) == 6
    middle = chunks[2]
    stamps = {p: p.stat().st_mtime_ns for p in chunks if p != middle}
    middle.unlink()
    (tmp_path / "results.parquet").unlink()
    again = sweep("coulomb-servo", axes, out=tmp_path, **kw)
    pd.testing.assert_frame_equal(again, full)
    assert middle.exists()
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())  # only the missing chunk was redone


def test_a_scenario_t0_is_honoured_by_runs_and_by_sweeps(tmp_path):
    text = (
        packaged("coulomb-servo")
        .read_text()
        .replace("t_end = 10.0", "t0 = 1.0\nt_end = 3.0")
        .replace("after = 5.0", "after = 2.0")
    )
    f = tmp_path / "t0.toml"
    f.write_text(text)
    sc = load(f)
    assert sc.simulation.t0 == 1.0
    res = sc.run(next(s for s in sc.laws if s.label == "Huang"))
    assert res.time[0] == 1.0 and res.time[-1] == pytest.approx(3.0) and res.time.size == 2001
    df = sweep(f, {"plant.theta[0]": [0.3]}, laws=["Huang"], metrics=["iae_e1", "settling_time_e1"])
    m = res.metrics(**sc.metrics)
    assert df["iae_e1"][0] == pytest.approx(m["iae_e1"], rel=1e-12)
    assert df["settling_time_e1"][0] == m["settling_time_e1"]


def test_a_store_keeps_the_trace_and_a_law_without_V_has_no_V_metrics(tmp_path):
    df = sweep(
        "coulomb-servo",
        {"plant.theta[0]": [0.2, 0.4]},
        laws=["uncompensated", "Huang"],
        trace_every=2500,
        metrics=["iae_e1", "V_max_increase", "V_max_increase_rel"],
        out=tmp_path,
        progress=False,
    )
    assert df[df["law"] == "uncompensated"][["V_max_increase", "V_max_increase_rel"]].isna().all().all()
    assert np.isfinite(df[df["law"] == "Huang"]["V_max_increase"]).all()
    mem = sweep(
        "coulomb-servo",
        {"plant.theta[0]": [0.2, 0.4]},
        laws=["uncompensated", "Huang"],
        trace_every=2500,
        metrics=["iae_e1"],
    )
    files = df.attrs["trace_files"]
    assert len(files) == 2
    for f, law_pos, label in zip(files, (0, 1), ("uncompensated", "Huang")):
        with np.load(f) as data:
            runs = data["run"].tolist()
            assert runs == [2 * i + law_pos for i in range(2)]
            tr = mem.attrs["trace"][label]
            assert data["columns"].tolist() == tr["columns"] and len(tr["columns"]) == 11 + law_pos
            assert np.array_equal(
                data["trace"], tr["data"][[tr["run"].tolist().index(r) for r in runs]], equal_nan=True
            )


def test_a_store_with_an_unreadable_manifest_is_refused_naming_out(tmp_path):
    (tmp_path / "sweep.json").write_text("{not json")
    with pytest.raises(InputError, match="holds another sweep") as err:
        sweep("coulomb-servo", {"plant.theta[0]": [0.3]}, laws=["Huang"], out=tmp_path, progress=False)
    assert err.value.field == "out"


def test_constants_are_axes_of_the_plant_and_of_the_reference(tmp_path):
    text = packaged("coulomb-servo").read_text()
    text = text.replace('x1d = "cos(t)"', 'x1d = "A*cos(t)"\nconstants = {A = 1.0}').replace(
        "x0 = [0.5, 0.0]", 'x0 = [0.5, 0.0]\nconstants = {c = 0.0}\nforces = ["c*x1"]'
    )
    f = tmp_path / "c.toml"
    f.write_text(text)
    df = sweep(
        f, {"reference.constants.A": [0.5, 1.0], "plant.constants.c": [0.0, 2.0]}, laws=["Huang"], metrics=["iae_e1"]
    )
    sc = load(f)
    for _, row in df.iterrows():
        plant = ac.Plant(
            order=2, basis=["sign(x2)"], theta=[0.3], constants={"c": row["plant.constants.c"]}, forces=["c*x1"]
        )
        ref = ac.Reference("A*cos(t)", constants={"A": row["reference.constants.A"]})
        res = ac.simulate(plant, sc.control, ac.laws.Huang(), ref, x0=sc.x0, t_end=10, dt=1e-3)
        assert row["iae_e1"] == pytest.approx(res.metrics(**sc.metrics)["iae_e1"], rel=1e-12)
    assert df["iae_e1"].nunique() == 4
    with pytest.raises(InputError, match=r"the plant has no constant 'x' \(its constants: c\)"):
        sweep(f, {"plant.constants.x": [1.0]}, laws=["Huang"])
    with pytest.raises(InputError, match=r"the reference has no constant 'x' \(its constants: A\)"):
        sweep(f, {"reference.constants.x": [1.0]}, laws=["Huang"])


BAD_SPECS = {  # axis spec -> the whole message of the error, as a sweep file reports it
    "[0.1, true]": "a grid must be a list of numbers, got True",
    '[0.1, "a"]': "a grid must be a list of numbers, got 'a'",
    "[0.1, inf]": "a grid must hold finite numbers",
    "{low = 0.1, high = 0.2}": "distribution must be one of uniform, normal, log-uniform, integers, got None",
    '{distribution = "uniform", low = 0.1, high = 0.2, seed = -1}': "seed must be an integer >= 0, got -1",
    '{distribution = "uniform", low = 0.1, high = 0.2, seed = 1.5}': "seed must be an integer >= 0, got 1.5",
    '{distribution = "uniform", low = 0.1, high = 0.2, seed = true}': "seed must be an integer >= 0, got True",
    '{distribution = "uniform", low = 0.1, high = 0.2, mean = 1}': (
        "unknown key 'mean' of a uniform distribution; it takes low, high and seed"
    ),
    '{distribution = "normal", mean = 0.1}': "a normal distribution needs a number 'std'",
    '{distribution = "normal", mean = 0.1, std = true}': "a normal distribution needs a number 'std'",
    '{distribution = "normal", mean = 0.1, std = 0}': "std must be > 0, got 0.0",
    '{distribution = "uniform", low = 0.2, high = 0.2}': "high must be > low, got low = 0.2, high = 0.2",
    '{distribution = "log-uniform", low = -1, high = 0.2}': "a log-uniform distribution needs low > 0, got -1.0",
    '"0.3"': "must be a list of values (a grid) or a table {distribution = 'uniform', low = ..., high = ...}",
    '{distribution = "uniform", low = -inf, high = 0.2}': "a uniform distribution needs a number 'low'",
}


@pytest.mark.parametrize("spec", list(BAD_SPECS))
def test_a_bad_axis_in_a_sweep_file_names_the_file_the_axis_and_what_is_wrong(spec, tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(f'base = "yoo-yang-2005"\nruns = 2\n[axes]\n"plant.theta[0]" = {spec}\n')
    with pytest.raises(InputError) as err:
        load_spec(f)
    assert str(err.value) == f"{f}: axes.'plant.theta[0]': {BAD_SPECS[spec]}"
    assert err.value.field == "axes.'plant.theta[0]'" and err.value.file == str(f)


def test_vector_law_settings_and_poles_are_axes(tmp_path):
    df = sweep(
        "yoo-yang-2005",
        {"laws.proposed.theta_hat0[1]": [0.0, 0.05], "laws[2].gamma": [60.0]},
        laws=["proposed"],
        metrics=["iae_e1"],
    )
    sc = load(packaged("yoo-yang-2005"))
    for _, row in df.iterrows():
        law = ac.laws.SpeedGradient(gamma=60.0, theta_hat0=[0.0, row["laws.proposed.theta_hat0[1]"], 0.0])
        res = ac.simulate(sc.plant, sc.control, law, sc.reference, x0=sc.x0, t_end=10, dt=1e-3)
        assert row["iae_e1"] == pytest.approx(res.metrics(**sc.metrics)["iae_e1"], rel=1e-12)
    assert df["iae_e1"].nunique() == 2
    f = tmp_path / "p.toml"
    f.write_text(packaged("yoo-yang-2005").read_text().replace("gains = [10.0, 5.0]", "poles = [-2.0, -3.0]"))
    df = sweep(f, {"control.poles[1]": [-3.0, -4.0]}, laws=["Huang"], metrics=["iae_e1"])
    for _, row in df.iterrows():
        control = ac.LinearizingControl(poles=[-2.0, row["control.poles[1]"]])
        res = ac.simulate(sc.plant, control, ac.laws.Huang(), sc.reference, x0=sc.x0, t_end=10, dt=1e-3)
        assert row["iae_e1"] == pytest.approx(res.metrics(**sc.metrics)["iae_e1"], rel=1e-12)
    with pytest.raises(InputError, match=re.escape("the base scenario gives control.poles, so vary control.poles[i]")):
        sweep(f, {"control.gains[0]": [1.0]}, laws=["Huang"])
    df = sweep("yoo-yang-2005", {"laws.proposed.theta_hat0[3]": [0.0]}, laws=["proposed"], metrics=["iae_e1"])
    assert df["status"][0] == (
        "rejected: laws.proposed.theta_hat0[3]: index 3 is out of range (theta_hat0 has 3 values)"
    )


def test_seed_zero_is_a_seed_and_an_api_axis_error_names_the_axis():
    df = sweep(
        "yoo-yang-2005",
        {"plant.theta[0]": {"distribution": "uniform", "low": 0.1, "high": 0.5, "seed": 0}},
        laws=["proposed"],
        runs=3,
        metrics=["iae_e1"],
    )
    assert np.array_equal(df["plant.theta[0]"].to_numpy(), np.random.default_rng(0).uniform(0.1, 0.5, 3))
    with pytest.raises(InputError) as err:
        sweep("yoo-yang-2005", {"plant.mass": [1.0]}, laws=["proposed"])
    assert str(err.value).startswith("sweep: axis 'plant.mass': not a path that can vary; allowed: plant.theta[i]")


def test_heat_maps_share_one_colour_scale_and_show_medians(monkeypatch, tmp_path):
    from adaptcomp import plots

    axes = {"control.gains[0]": [6.0, 10.0], "control.gains[1]": [4.0, 5.0, 6.0]}
    df = sweep("yoo-yang-2005", axes, laws=["Huang", "proposed"], metrics=["iae_e1"])
    figs = plots.sweep_figures(df, list(axes), ["iae_e1"], grid_axes=list(axes))  # no folder: the Figures
    assert len(figs) == 3  # one per axis, and the heat map
    heat = figs[-1]
    images = [a.images[0] for a in heat.axes if a.images]
    assert len(images) == 2 and images[0].get_clim() == images[1].get_clim()
    lo, hi = images[0].get_clim()
    assert lo == pytest.approx(df["iae_e1"].min()) and hi == pytest.approx(df["iae_e1"].max())
    assert all("median iae_e1" in a.get_title() for a in heat.axes if a.images)


def test_a_diverged_run_has_no_metrics_that_look_valid(case):
    res = ac.simulate(case["plant"], case["control"], ac.laws.SpeedGradient(gamma=1e7), case["reference"],
                      x0=case["x0"], t_end=2.0, on_divergence="return")  # fmt: skip
    assert res.status == "diverged"
    m = res.metrics()
    assert np.isnan(m["iae_e1"]) and np.isnan(m["settling_time_e1"]) and np.isnan(m["theta_conv_time"])
    assert np.isfinite(res.metrics(partial=True)["iae_e1"])  # the recorded part, when asked for


def test_latin_hypercube_and_sobol_sampling_fill_the_space_evenly():
    axes = {"plant.theta[0]": {"distribution": "uniform", "low": 0.2, "high": 0.4},
            "plant.theta[1]": {"distribution": "log-uniform", "low": 0.01, "high": 1.0}}  # fmt: skip
    df = sweep("yoo-yang-2005", axes, laws=["proposed"], runs=10, seed=3, metrics=["iae_e1"], sampling="lhs")
    u0 = (df["plant.theta[0]"].to_numpy() - 0.2) / 0.2
    u1 = (np.log(df["plant.theta[1]"].to_numpy()) - np.log(0.01)) / (np.log(1.0) - np.log(0.01))
    for u in (u0, u1):  # one sample in each tenth of each axis: a Latin hypercube
        assert sorted(np.floor(u * 10).astype(int)) == list(range(10))
    sob = sweep("yoo-yang-2005", axes, laws=["proposed"], runs=8, seed=3, metrics=["iae_e1"], sampling="sobol")
    assert sob["plant.theta[0]"].between(0.2, 0.4).all() and sob["plant.theta[0]"].nunique() == 8
    with pytest.raises(SweepError, match="sampling: must be one of random, lhs, sobol"):
        sweep("yoo-yang-2005", axes, runs=4, sampling="grid")
    seeded = {"plant.theta[0]": {"distribution": "uniform", "low": 0.2, "high": 0.4, "seed": 1}}
    with pytest.raises(SweepError, match="remove the axis' own seed"):
        sweep("yoo-yang-2005", seeded, runs=4, sampling="lhs")


def test_a_store_makes_its_folder_with_the_parents_and_says_which_extra_it_needs(tmp_path, monkeypatch):
    """From the mutation run of sweep/store.py: an output folder two levels below what exists is made
    whole, and without pyarrow the store names its extra and the field out."""
    from adaptcomp.sweep.store import Store

    out = tmp_path / "new" / "deeper"
    df = sweep("coulomb-servo", {"plant.theta[0]": [0.3]}, laws=["Huang"], metrics=["iae_e1"], out=out,
               progress=False)  # fmt: skip
    assert (out / "chunks").is_dir() and len(list((out / "chunks").glob("*.parquet"))) == 1 and len(df) == 1
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)  # as if pyarrow were not installed
    with pytest.raises(InputError, match=r"^out needs pyarrow, an optional dependency: pip install "
                                         r"'adaptcomp\[arrow\]'$") as err:  # fmt: skip
        Store(tmp_path / "other", None, {})
    assert err.value.field == "out" and not (tmp_path / "other").exists()
