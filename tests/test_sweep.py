"""Parameter studies (`curvetrack sweep`): Dask against a plain loop, failed points, a killed
worker, resuming, Ctrl-C and bad study files."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from studies.execution import run_sweep
from studies.store import read_summary, read_table
from studies.study_file import load_study

FREQUENCY = """[study]
kind = "frequency"
decay = {decay}

[axes]
"track.R" = [150.0, inf]
"track.kv" = {{start = 40e6, stop = 120e6, num = {num}}}

[[plot]]
metric = "mobility_vertical_peak"
x = "track.kv"
lines = "track.R"
"""


def _write(tmp_path, text, name="study.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _metrics(rows):
    skip = {"elapsed [s]", "folder"}
    return [{k: v for k, v in r.items() if k not in skip} for r in rows]


@pytest.fixture(scope="module")
def fixed_sinusoid(tmp_path_factory, track_fmu):
    """A short sinusoid scenario with fixed contacts, and a study folder whose FMU cache
    holds the session's track FMU (its track and contacts), so only vehicles are built."""
    from vehicle_demo import fmu_cache
    from vehicle_demo.scenario import builtin

    root = tmp_path_factory.mktemp("sweep_cosim")
    text = builtin("sinusoid").read_text().replace('contact = "rolling"', 'contact = "fixed"')
    scen = root / "base.toml"
    scen.write_text(text.replace("duration = 0.3", "duration = 0.01"))

    def seeded(folder: Path) -> Path:
        from studies.study_file import apply
        from vehicle_demo.scenario import from_mapping

        (folder / "fmu_cache").mkdir(parents=True, exist_ok=True)
        study = load_study(root / "cosim.toml")
        sc = from_mapping(apply(study.base, study.points()[0].values))
        shutil.copy2(track_fmu, fmu_cache.track_fmu_path(sc, folder / "fmu_cache"))
        return folder

    (root / "cosim.toml").write_text(
        """[study]
kind = "co-simulation"
base = "base.toml"
runtime = "pythonfmu"

[axes]
speed = [15.0, 20.0, 25.0]
"roughness.amplitude" = [1e-5, 3e-5]

[[plot]]
metric = "wheel_1.dynamic_factor"
x = "speed"
lines = "roughness.amplitude"
"""
    )
    return root, seeded


def test_two_worker_cosimulation_study_equals_the_plain_loop(fixed_sinusoid, tmp_path):
    """Six co-simulation points on a 2-worker LocalCluster give exactly the rows of the
    same points run one by one in this process without Dask (the runs are deterministic,
    so any difference would be the scheduling's doing); the plot is written, the shared
    track FMU is not rebuilt and each vehicle FMU is built once."""
    root, seeded = fixed_sinusoid
    study = load_study(root / "cosim.toml")
    cache_before = sorted(p.name for p in seeded(tmp_path / "dask").joinpath("fmu_cache").iterdir())
    rep = run_sweep(study, tmp_path / "dask", workers=2, progress=False)
    seeded(tmp_path / "loop")
    ref = run_sweep(study, tmp_path / "loop", workers=0, progress=False)
    assert rep.computed == ref.computed == 6 and not rep.failed and not ref.failed
    a, b = read_table(rep.table), read_table(ref.table)
    assert _metrics(a) == _metrics(b)
    assert [r["point"] for r in a] == list(range(6))
    assert all(r["wheel_1.dynamic_factor [-]"] > 1.0 for r in a)
    assert rep.plots and rep.plots[0].exists()
    cache = sorted(p.name for p in (tmp_path / "dask" / "fmu_cache").iterdir())
    tracks = [n for n in cache if n.startswith("CurvedTrack")]
    assert tracks == [n for n in cache_before if n.startswith("CurvedTrack")]
    assert len([n for n in cache if n.startswith("TwoAxleVehicle")]) == 6
    for r in a:
        assert (tmp_path / "dask" / r["folder"] / "forces.csv").exists()


def test_bad_point_is_recorded_and_the_others_complete(tmp_path):
    """A negative pad stiffness fails its point with the parameter's own message; the
    other points complete, the report and the table list the failure."""
    text = FREQUENCY.format(decay="false", num=2).replace(
        '"track.kv" = {start = 40e6, stop = 120e6, num = 2}', '"track.kv" = [-5e7, 6e7]'
    )
    study = load_study(_write(tmp_path, text))
    rep = run_sweep(study, tmp_path / "out", workers=2, progress=False)
    rows = read_table(rep.table)
    assert len(rows) == 4 and rep.computed == 4
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(failed) == 2 and all("kv" in r["error"] and "allowed" in r["error"] for r in failed)
    assert set(rep.failed) == {r["point"] for r in failed}
    assert all(r["status"] == "ok" for r in rows if r["track.kv [N/m]"] > 0)
    # Failed points have their rows (the error): the study is complete.
    assert read_summary(rep.table.parent)["complete"] is True
    import pyarrow.parquet as pq  # a test dependency: the optional Parquet table

    table = pq.read_table(rep.parquet).to_pydict()
    assert table["status"] == [r["status"] for r in rows]
    peak = "mobility_vertical_peak [m/(N s)]"
    assert [v for v in table[peak] if v == v] == [r[peak] for r in rows if r[peak] == r[peak]]


def test_killed_worker_is_rescheduled(tmp_path):
    """Killing a worker process in the middle of a study: Dask reruns its point elsewhere
    and the finished table has every point exactly once, all of them computed."""
    from distributed import Client, LocalCluster

    study = load_study(_write(tmp_path, FREQUENCY.format(decay="true", num=2)))
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True)
    client = Client(cluster)
    killed = []

    def kill_one():
        deadline = time.time() + 120
        while time.time() < deadline and not killed:
            info = client.processing()
            busy = [w for w, tasks in info.items() if tasks]
            if busy:
                pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
            time.sleep(0.2)

    thread = threading.Thread(target=kill_one)
    thread.start()
    try:
        rep = run_sweep(
            study, tmp_path / "out", scheduler=cluster.scheduler_address, progress=False
        )
    finally:
        thread.join()
        client.close()
        cluster.close()
    assert killed
    rows = read_table(rep.table)
    assert sorted(r["point"] for r in rows) == list(range(4))
    assert all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]


def test_resume_computes_only_the_missing_points(tmp_path):
    """With two rows removed (an interrupted run), the same study computes exactly those
    two and reproduces their rows; a folder holding another study is refused."""
    study = load_study(_write(tmp_path, FREQUENCY.format(decay="false", num=2)))
    out = tmp_path / "out"
    first = run_sweep(study, out, workers=0, progress=False)
    rows = read_table(first.table)
    for r in rows[1:3]:
        (out / r["folder"] / "row.json").unlink()
    again = run_sweep(study, out, workers=0, progress=False)
    assert (again.computed, again.skipped) == (2, 2)
    assert _metrics(read_table(again.table)) == _metrics(rows)
    other = load_study(_write(tmp_path, FREQUENCY.format(decay="false", num=3), "other.toml"))
    with pytest.raises(ValueError, match="another study"):
        run_sweep(other, out, workers=0, progress=False)


def _default_sigint() -> None:
    """In the child before exec: SIGINT back to its default disposition. A shell without
    job control starts background commands (``make test &``) with SIGINT ignored, which
    their children inherit, and Python then installs no KeyboardInterrupt handler; a
    terminal's Ctrl-C reaches a process whose SIGINT is the default."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_leaves_a_resumable_folder(tmp_path):
    """SIGINT during ``curvetrack sweep``: exit status 130 with a message saying how to
    resume, the rows so far and a table in the folder that lists every point, the ones
    without a result as ``not run``, and a ``summary.json`` saying the table is not
    complete and why; the same command then computes only the rest, and the table has
    every point once and is marked complete."""
    study = _write(tmp_path, FREQUENCY.format(decay="true", num=2))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "curvetrack", "sweep", str(study), "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--workers", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=_default_sigint,
    )  # fmt: skip
    deadline = time.time() + 300
    while time.time() < deadline and not list(out.glob("points/*/row.json")):
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "run the same command again" in err
    done = len(list(out.glob("points/*/row.json")))
    table = read_table(out / "results.csv")
    assert 1 <= done < 4 and [r["point"] for r in table] == [0, 1, 2, 3]
    assert sorted(r["status"] for r in table) == ["not run"] * (4 - done) + ["ok"] * done
    summary = read_summary(out)
    assert summary["complete"] is False and "interrupted" in summary["incomplete_reason"]
    assert (summary["ok"], summary["not run"]) == (done, 4 - done)
    proc = subprocess.run([*cmd, "--workers", "0"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert f"{4 - done} computed, {done} done before" in proc.stdout
    table = read_table(out / "results.csv")
    assert [(r["point"], r["status"]) for r in table] == [(i, "ok") for i in range(4)]
    assert read_summary(out) == {"complete": True, "points": 4, "ok": 4, "failed": 0, "not run": 0}


def test_killed_sweep_is_never_taken_for_complete(tmp_path):
    """A sweep killed outright (SIGKILL: no handler runs) must not leave a folder that
    reads as a finished study: ``summary.json`` says not complete from the start of the
    run, and the table lists the points not run."""
    study = _write(tmp_path, FREQUENCY.format(decay="true", num=2))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "curvetrack", "sweep", str(study), "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--workers", "0"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.time() + 300
    while time.time() < deadline and not list(out.glob("points/*/row.json")):
        time.sleep(0.2)
    proc.kill()
    proc.wait(timeout=60)
    summary = read_summary(out)
    assert summary["complete"] is False and "killed" in summary["incomplete_reason"]
    table = read_table(out / "results.csv")
    assert [r["point"] for r in table] == [0, 1, 2, 3]
    assert {r["status"] for r in table} <= {"ok", "not run"}


@pytest.mark.parametrize(
    "text, message",
    [
        ('[study]\nkind = "frequency"\ncolour = 1\n[axes]\n"track.R" = [300.0]\n', "colour"),
        ('[axes]\n"track.R" = []\n', "empty"),
        ('[axes]\n"track.R" = ["wide"]\n', "must be a number"),
        ('[axes]\n"roughness.seed" = [1.5]\n', "must be an integer"),
        ('[axes]\n"track.colour" = [1.0]\n', "not a field"),
        ('[study]\nkind = "frequency"\n[axes]\nspeed = [10.0]\n', "track only"),
        ("[axes]\nspeed = {start = 1.0, stop = 2.0}\n", "range table|give a list"),
        ("[axes]\nspeed = {range = 0}\n", "range must be"),
        (
            "[study]\nzip = [['speed', 'track.R']]\n[axes]\nspeed = [1.0, 2.0]\n"
            '"track.R" = [300.0]\n',
            "equal lengths",
        ),
        (
            '[axes]\nspeed = [10.0]\n[[plot]]\nmetric = "wheel_1.dynamic_factor"\nx = "track.R"\n',
            "not an axis",
        ),
        ('[axes]\nspeed = [10.0]\n[[plot]]\nmetric = "wheel_1.colour"\n', "not a co-simulation"),
        ('[study]\nbase = "nonesuch"\n[axes]\nspeed = [10.0]\n', "no built-in scenario"),
        ("[sweep]\n[axes]\nspeed = [10.0]\n", "unknown section"),
        ("[study]\n", "at least one axis"),
        ('[study]\nname = ".."\n[axes]\nspeed = [10.0]\n', "plain folder name"),
        ('[study]\nname = "."\n[axes]\nspeed = [10.0]\n', "plain folder name"),
        ('[study]\nname = "a/b"\n[axes]\nspeed = [10.0]\n', "plain folder name"),
        (
            '[axes]\n"roughness.seed" = {range = 1000000000}\n',
            "range must be an integer from 1 to 10000",
        ),
        (
            "[axes]\nspeed = {start = 1.0, stop = 2.0, num = 1000000000}\n",
            "num must be an integer from 1 to 10000",
        ),
        (
            "[axes]\nspeed = {start = 1.0, stop = 2.0, num = 300}\n"
            '"track.R" = {start = 100.0, stop = 900.0, num = 300}\n'
            '"roughness.seed" = {range = 300}\n'
            '"vehicle.kz" = {start = 1e6, stop = 2e6, num = 300}\n',
            "8,100,000,000 points; at most 100,000",
        ),
    ],
)
def test_bad_study_files_are_refused_before_anything_runs(tmp_path, text, message):
    """Structural problems of a study file are refused by `load_study` naming the field,
    and the CLI exits with status 2 before creating any results folder."""
    path = _write(tmp_path, text)
    with pytest.raises(ValueError, match=message):
        load_study(path)
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "curvetrack", "sweep", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "error" in proc.stderr
    assert not out.exists()


def test_dotted_and_quoted_axis_keys_are_the_same_axes(tmp_path):
    """TOML dotted keys (``track.R = [...]``, what a TOML user writes and how scenario files
    spell tables) name the same axes as quoted ones (``"track.R" = [...]``); the dotted
    form used to be refused as "axis 'track' is not a field"."""
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    dotted = load_study(
        _write(tmp_path / "a", "[axes]\ntrack.R = [150.0, 300.0]\nvehicle.kz = [1e6]\n")
    )
    quoted = load_study(
        _write(tmp_path / "b", '[axes]\n"track.R" = [150.0, 300.0]\n"vehicle.kz" = [1e6]\n')
    )
    assert dotted.axes == quoted.axes == {"track.R": [150.0, 300.0], "vehicle.kz": [1e6]}


def test_corrupt_study_record_is_refused_naming_it(tmp_path):
    """A results folder whose study.json is not JSON, or JSON that is not a study's record
    ([1, 2, 3], null), is refused naming the file (a JSON error without the file, or an
    AttributeError traceback, before)."""
    from studies.store import ResultsFolder

    study = load_study(_write(tmp_path, "[axes]\nspeed = [10.0]\n"))
    for k, text in enumerate(["not json", "[1, 2, 3]", "null"]):
        out = tmp_path / f"out{k}"
        out.mkdir()
        (out / "study.json").write_text(text)
        with pytest.raises(ValueError, match="study.json"):
            ResultsFolder(study, out).prepare()


def test_product_and_zip_expansion(tmp_path):
    """Axes cross in file order; a zip group advances together; ranges expand as
    documented (integers from {range}, linear and log {start, stop, num})."""
    text = """[study]
zip = [["speed", "roughness.amplitude"]]
[axes]
speed = [10.0, 20.0]
"track.R" = {start = 100.0, stop = 1000.0, num = 2, spacing = "log"}
"roughness.amplitude" = [1e-5, 2e-5]
"roughness.seed" = {range = 2}
"""
    study = load_study(_write(tmp_path, text))
    pts = [p.values for p in study.points()]
    assert len(pts) == 8
    assert all((p["speed"], p["roughness.amplitude"]) in {(10.0, 1e-5), (20.0, 2e-5)} for p in pts)
    assert {p["track.R"] for p in pts} == {100.0, 1000.0}
    assert {p["roughness.seed"] for p in pts} == {0, 1}
    assert len({p_.key for p_ in study.points()}) == 8


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda d: str(d / "no_such_file.json"), "does not exist"),
        (lambda d: _write(d, "not json", "s.json"), "not a Dask scheduler file"),
        (lambda d: _write(d, '{"id": "x"}', "s.json"), "holds no scheduler address"),
        (lambda d: "tcp://127.0.0.1:1", "cannot be reached"),
        (lambda d: "somewhere", "not an address"),
    ],
    ids=["missing file", "not json", "no address", "nobody listening", "not an address"],
)
def test_bad_scheduler_is_refused_before_the_results_folder(tmp_path, make, message):
    """``sweep --scheduler`` with a missing or malformed scheduler file, or an address
    nobody answers at, exits 2 within seconds naming it (a missing file used to hang for
    ever after the results folder was prepared; a malformed one ended in an AssertionError
    traceback from distributed), and the results folder is not created."""
    import time

    path = _write(tmp_path, "[axes]\nspeed = [10.0]\n")
    out = tmp_path / "out"
    t0 = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "curvetrack", "sweep", str(path), "--out", str(out)]
        + ["--scheduler", str(make(tmp_path))],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()
    assert time.perf_counter() - t0 < 60


def test_ctrl_c_with_dask_workers_prints_one_line(tmp_path):
    """Ctrl-C in a terminal signals the whole process group, the Dask worker processes
    included: the study stops with exit status 130 and its one-line message, and no worker
    prints a KeyboardInterrupt traceback (each used to)."""
    import os

    study = _write(tmp_path, FREQUENCY.format(decay="true", num=2))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "curvetrack", "sweep", str(study), "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--workers", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's foreground job
        preexec_fn=_default_sigint,
    )
    deadline = time.time() + 300
    while time.time() < deadline and not list(out.glob("points/*/row.json")):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "run the same command again" in err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
