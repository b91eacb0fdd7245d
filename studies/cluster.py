"""The Dask cluster a study runs on: a `LocalCluster` started for the run, or an existing
scheduler.

Workers are processes because pythonfmu keeps one logger per process (the FMUs of two
threads would share it) and the solver holds the GIL in numpy's small-array calls.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import threading
from pathlib import Path
from urllib.parse import urlparse

#: Seconds to reach an existing scheduler before the study is refused.
SCHEDULER_TIMEOUT = 10.0


def scheduler_address(scheduler: str, timeout: float = SCHEDULER_TIMEOUT) -> str:
    """The address of ``scheduler`` (an address such as ``tcp://host:8786``, or a Dask
    scheduler file), checked to be reachable within ``timeout`` s; ValueError naming the
    file or address otherwise. Called before the results folder is touched: a missing
    scheduler file used to make distributed wait for it for ever, and a malformed one
    ended in an AssertionError traceback."""
    path = Path(scheduler)
    if path.suffix == ".json" or path.exists():
        if not path.is_file():
            raise ValueError(f"scheduler file {path} does not exist")
        try:
            info = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"scheduler file {path} is not a Dask scheduler file: {exc}") from None
        address = info.get("address") if isinstance(info, dict) else None
        if not isinstance(address, str):
            raise ValueError(
                f"scheduler file {path} holds no scheduler address (a JSON object with an "
                "'address' such as tcp://host:8786)"
            )
    else:
        address = scheduler
    url = urlparse(address)
    try:
        host, port = url.hostname, url.port
    except ValueError:
        host = port = None
    if url.scheme not in ("tcp", "tls") or host is None or port is None:
        raise ValueError(
            f"scheduler {address!r} is not an address such as tcp://host:8786 (or a scheduler "
            "file ending in .json)"
        )
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        raise ValueError(
            f"scheduler {address} cannot be reached within {timeout:g} s: {exc.strerror or exc}"
        ) from None
    return address


def connect(workers: int | None = None, scheduler: str | None = None):
    """``(client, cluster)``: a client of the scheduler ``scheduler`` (an address, or a
    scheduler file; see `scheduler_address`) with ``cluster`` None, or of a `LocalCluster`
    of ``workers`` worker processes (default: one per core) started here, which the
    caller closes."""
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler_address(scheduler), timeout=SCHEDULER_TIMEOUT), None
    import logging

    import dask

    cores = os.cpu_count() or 1
    n = workers or cores
    # Dask gives each worker process one BLAS/OpenMP thread; here the cores are shared out
    # among the workers instead, so that fewer workers than cores still use them all. The
    # workers' statistical profiler samples every thread's stack at 100 Hz; with the GIL
    # handed back and forth at every FMI call of a pythonfmu FMU it slowed co-simulation
    # points by a tenth (measured), for a profile nobody reads here.
    # Dask also sets MALLOC_TRIM_THRESHOLD_ in its workers, which turns off glibc's
    # adaptive mmap threshold: every large numpy temporary is then mapped and unmapped
    # afresh, and the frequency points ran about 45 % slower than in a plain process
    # (measured). The workers keep glibc's defaults.
    threads = str(max(1, cores // n))
    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
    environ.pop("MALLOC_TRIM_THRESHOLD_", None)
    environ.update(
        {k: threads for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
    )
    settings = {
        "distributed.worker.profile.enabled": False,
        "distributed.nanny.pre-spawn-environ": environ,
    }
    # Ctrl-C in a terminal signals the whole process group: the worker processes (started
    # with SIGINT ignored, which they inherit) leave it to this process, which stops the
    # study and closes the cluster, instead of each printing a KeyboardInterrupt traceback.
    ignore = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if ignore else None
    try:
        with dask.config.set(settings):
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,  # pythonfmu: one logger per process (module docstring)
                dashboard_address=":0",
                # Workers' own logs up to ERROR are noise here: a failing point is recorded
            # in its row, and a worker lost on Ctrl-C logs its broken heartbeat.
            silence_logs=logging.CRITICAL,
            )
    finally:
        if ignore:
            signal.signal(signal.SIGINT, previous)
    return Client(cluster), cluster


def quiet_cluster_logs() -> None:
    """Silence the distributed logs of this process (below CRITICAL) for the rest of the
    run: what a cluster closed under running tasks logs is noise to the user."""
    import logging

    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL)


def dashboard(client) -> str | None:
    try:
        services = client.scheduler_info().get("services", {})
    except Exception:  # noqa: BLE001 - the dashboard is a convenience only
        return None
    return client.dashboard_link if "dashboard" in services else None
