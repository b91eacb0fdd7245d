"""Running a study (`studies.study_file`) locally or on Dask: points in parallel, nothing
lost.

Re-running the same command skips every point with a row in the results folder
(`studies.store`; failed points too, unless ``retry_failed``); a folder holding another
study is refused. The table (every point: ``ok``, ``failed`` or ``not run``) and
``summary.json`` (``"complete"`` and why not) are written atomically before the first
point runs, at the end and after an interrupt or an error; the plots at the end.

Execution: a `distributed.LocalCluster` started for the run (the default: one worker
process per core, one thread each) or an existing scheduler (``scheduler`` address or a
scheduler file), `studies.cluster`. Every track FMU is built once, by one task, and the
points that need it depend on that task; the cache lives in the results folder, which on a
cluster must be a shared file system. With ``workers=0`` the points run one by one in this
process, without Dask.
"""

from __future__ import annotations

import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from .cluster import connect, dashboard, quiet_cluster_logs, scheduler_address
from .plots import write_plots
from .progress import Progress
from .store import ResultsFolder, not_run_row, write_summary, write_table
from .study_file import Point, Study, apply
from .tasks import build_track, build_vehicle, point_task, run_point


class SweepInterrupted(Exception):
    """Ctrl-C during a sweep: the rows so far are kept and the folder is resumable."""


@dataclass
class SweepReport:
    """What a sweep did: points in the study, computed now, skipped (done before),
    failed (point → message) and the files written."""

    total: int
    computed: int = 0
    skipped: int = 0
    failed: dict = field(default_factory=dict)
    table: Path | None = None
    parquet: Path | None = None
    plots: list = field(default_factory=list)
    dashboard: str | None = None


def error_message(exc: BaseException) -> str:
    """One line for a failed point: the message, with the type when it adds something."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    if isinstance(exc, ValueError) and text:
        return text
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def run_sweep(
    study: Study,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    runtime: str | None = None,
    log=print,
) -> SweepReport:
    """Run every point of ``study`` that has no row in ``out`` yet; see the module
    docstring. ``workers``: local worker processes (default: one per core; 0 runs the
    points here, one by one, without Dask); ``scheduler``: address (``tcp://host:8786``)
    or scheduler file of an existing cluster instead. ``runtime`` overrides the study's
    FMU runtime. Raises SweepInterrupted on Ctrl-C after writing the table."""
    from vehicle_demo import fmu_cache
    from vehicle_demo.scenario import from_mapping

    if workers is not None and (isinstance(workers, bool) or workers < 0):
        raise ValueError(f"workers must be an integer >= 0, got {workers!r}")
    runtime = runtime or study.runtime
    if scheduler:
        scheduler_address(scheduler)  # before the results folder is touched
    folder = ResultsFolder(study, Path(out))
    folder.prepare()
    points = study.points()
    report = SweepReport(total=len(points))
    rows = {}
    pending = []
    for p in points:
        row = folder.row(p)
        if row is not None and (row["status"] == "ok" or not retry_failed):
            rows[p.index] = row
        else:
            pending.append(p)
    report.skipped = len(rows)
    bar = Progress(len(points), report.skipped, progress)

    def finish(p: Point, metrics: dict | None, exc: BaseException | None, dt: float) -> None:
        if exc is None:
            rows[p.index] = folder.write_row(p, "ok", metrics, None, dt)
        else:
            msg = error_message(exc)
            rows[p.index] = folder.write_row(p, "failed", {}, msg, dt)
            report.failed[p.index] = msg
        report.computed += 1
        bar.update(exc is not None)

    # Points whose scenario does not validate fail here, before any work is scheduled.
    jobs = []
    for p in pending:
        data = apply(study.base, p.values)
        try:
            sc = from_mapping(data, source=f"point {p.folder}")
        except ValueError as exc:
            finish(p, None, exc, 0.0)
            continue
        jobs.append((p, data, sc))
    if progress and jobs:
        log(f"  {len(points)} points: {report.skipped} done before, {len(jobs)} to compute")

    def tables(reason: str | None) -> None:
        every = [rows.get(p.index) or not_run_row(p) for p in points]
        report.table, report.parquet = write_table(study, every, folder.out)
        write_summary(folder.out, every, reason=reason)

    # Until the run ends, the folder says it is not complete: a run killed outright
    # (SIGKILL, power loss) leaves a table of the points before it and this reason.
    tables("the run was still going or was killed before it finished")
    try:
        if jobs and workers == 0:
            _run_here(study, folder, jobs, runtime, finish)
        elif jobs:
            client, cluster = connect(workers, scheduler)
            try:
                report.dashboard = dashboard(client)
                if progress and report.dashboard:
                    log(f"  Dask dashboard: {report.dashboard}")
                _run_dask(client, study, folder, jobs, runtime, finish, fmu_cache)
            except KeyboardInterrupt:
                # Closing the cluster under the running points makes the scheduler, the
                # workers and the client log broken connections with tracebacks; the
                # interrupt is reported in one line instead.
                quiet_cluster_logs()
                raise
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()
    except KeyboardInterrupt:
        tables("interrupted (Ctrl-C); run the same command again to compute the rest")
        raise SweepInterrupted(
            f"interrupted: {len(rows)} of {len(points)} points have their rows in "
            f"{folder.out} (the table marks the rest 'not run'); run the same command "
            "again to compute the rest"
        ) from None
    except Exception as exc:
        tables(f"stopped by an error: {error_message(exc)}")
        raise
    tables(None)
    report.plots = write_plots(study, list(rows.values()), folder.out)
    for i, r in rows.items():
        if r["status"] == "failed":
            report.failed.setdefault(i, r["error"])
    return report


def _fmu_paths(sc, folder: ResultsFolder, runtime: str, fmu_cache) -> tuple[list[str], str]:
    tracks = [str(p) for p in fmu_cache.track_fmu_paths(sc, folder.cache, runtime)]
    return tracks, str(fmu_cache.vehicle_fmu_path(sc, folder.cache, runtime))


def _run_here(study, folder, jobs, runtime, finish) -> None:
    for p, data, sc in jobs:
        t0 = time.perf_counter()
        try:
            fmus = None
            if study.kind == "co-simulation":
                tracks = [
                    build_track(data, r, str(folder.cache), runtime)
                    for r in range(len(sc.rail_tracks()))
                ]
                fmus = (tracks, build_vehicle(data, str(folder.cache), runtime))
            metrics = run_point(
                study.kind, data, str(folder.folder(p)), decay=study.decay, fmus=fmus
            )
        except (KeyboardInterrupt, SystemExit):
            raise
        except Exception as exc:  # noqa: BLE001 - a failed point is recorded, not fatal
            finish(p, None, exc, time.perf_counter() - t0)
            continue
        finish(p, metrics, None, time.perf_counter() - t0)


def _run_dask(client, study, folder, jobs, runtime, finish, fmu_cache) -> None:
    from distributed import as_completed

    builds: dict[str, object] = {}
    futures = {}
    started = {}
    for p, data, sc in jobs:
        deps, tracks, vehicle = [], None, None
        if study.kind == "co-simulation":
            tracks, vehicle = _fmu_paths(sc, folder, runtime, fmu_cache)
            for r, path in enumerate(tracks):
                if path not in builds:
                    builds[path] = client.submit(
                        build_track, data, r, str(folder.cache), runtime,
                        key=f"build-{Path(path).stem}", pure=False,
                    )  # fmt: skip
                deps.append(builds[path])
            if vehicle not in builds:
                builds[vehicle] = client.submit(
                    build_vehicle, data, str(folder.cache), runtime,
                    key=f"build-{Path(vehicle).stem}", pure=False,
                )  # fmt: skip
            deps.append(builds[vehicle])
        fut = client.submit(
            point_task, study.kind, data, str(folder.folder(p)), study.decay, tracks, vehicle,
            *deps, key=f"point-{p.folder}-{uuid.uuid4().hex[:6]}", pure=False,
        )  # fmt: skip
        futures[fut] = p
        started[fut] = time.perf_counter()
    try:
        for fut in as_completed(list(futures)):
            p = futures[fut]
            dt = time.perf_counter() - started[fut]
            if fut.status == "finished":
                finish(p, fut.result(), None, dt)
            else:
                try:
                    exc = fut.exception()
                except Exception as e:  # noqa: BLE001 - e.g. a cancelled future
                    exc = e
                finish(p, None, exc if exc is not None else RuntimeError(fut.status), dt)
    finally:
        pending = [f for f in futures if not f.done()]
        if pending:
            client.cancel(pending + [b for b in builds.values() if not b.done()])
