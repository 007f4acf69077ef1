"""Clusters for the sweep tests, all on 127.0.0.1: a 2-worker LocalCluster in this process, and a
separately started `dask scheduler` with two `dask worker` processes (the "existing cluster")."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from sweep_helpers import free_port

BIN = Path(sys.executable).parent


@pytest.fixture(scope="session")
def local_client():
    from strainbeam_ros.sweep import runner

    with runner.connect(workers=2) as (client, info):
        yield client, info


def _wait_workers(client, n: int, timeout: float = 180.0):
    client.wait_for_workers(n, timeout=timeout)


@pytest.fixture(scope="session")
def external_cluster(tmp_path_factory):
    """(address, scheduler file, client): `dask scheduler --host 127.0.0.1` + 2 `dask worker --host 127.0.0.1
    --nthreads 1`."""
    from distributed import Client

    port = free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    logs = tmp_path_factory.mktemp("dask_logs")
    sched_file = logs / "scheduler.json"
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(sched_file)],
                              stdout=subprocess.DEVNULL, stderr=open(logs / "scheduler.log", "wb"), env=env,
                              start_new_session=True)]
    for i in range(2):
        procs.append(subprocess.Popen([str(BIN / "dask"), "worker", addr, "--host", "127.0.0.1", "--nthreads", "1",
                                       "--no-dashboard",
                                       "--dashboard-address", "127.0.0.1:0", "--name", f"w{i}"],
                                      stdout=subprocess.DEVNULL, stderr=open(logs / f"worker{i}.log", "wb"),
                                      env=env, start_new_session=True))
    client = None
    try:
        client = Client(addr, timeout=120)
        _wait_workers(client, 2)
        yield addr, sched_file, client
    finally:
        if client is not None:
            client.close()
        for p in reversed(procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()

