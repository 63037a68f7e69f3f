"""phyllo.lut on a real Dask cluster: a scheduler and two workers started as separate
processes (``dask scheduler``, ``dask worker``) on 127.0.0.1, stopped by process id.
The table computed there is bit-identical to the local one; a worker killed mid-run
changes nothing; a run killed mid-way completes when run again, identical, computing
only the chunks it lacked."""

import os
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import phyllo
from phyllo.lut import _store

xr = pytest.importorskip("xarray")
distributed = pytest.importorskip("distributed")
pytest.importorskip("zarr")
pytest.importorskip("scipy")

#: An ABM-B table solved leaf by leaf (no depth table): chunks of a few tenths of a
#: second, so that a run can be stopped in the middle.
ARGS = {
    "model": "abmb",
    "vary": {
        "chlorophyll_a_g_cm3": (0.001, 0.006),
        "carotenoids_g_cm3": (0.0002, 0.002),
        "thickness_m": (1e-4, 4e-4),
    },
    "samples": 480,
    "sides": "both",
    "wavelengths_nm": list(range(400, 2501, 50)),
    "chunk": 40,
    "table": False,
}
CHUNKS = 12


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "dask", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        os.kill(p.pid, signal.SIGTERM)
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.kill(p.pid, signal.SIGKILL)
            p.wait()


def worker(address: str, name: str) -> subprocess.Popen:
    return start(
        "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
        "--no-nanny", "--no-dashboard", "--name", name,
    )  # fmt: skip


@pytest.fixture(scope="module")
def cluster(request):
    """``(address, [worker processes])``: a scheduler and two single-thread workers."""
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [
        start("scheduler", "--host", "127.0.0.1", "--port", str(port),
              "--no-dashboard")
    ]  # fmt: skip
    request.addfinalizer(lambda: [stop(p) for p in reversed(procs)])
    workers = [worker(address, f"w{i}") for i in (1, 2)]
    procs += workers
    deadline = time.monotonic() + 60
    while True:
        try:
            with distributed.Client(address, timeout=2) as c:
                c.wait_for_workers(2, timeout=max(1, deadline - time.monotonic()))
            break
        except (OSError, TimeoutError):
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)
    return address, procs


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The table computed on this machine's own LocalCluster."""
    path = tmp_path_factory.mktemp("local") / "t.zarr"
    ds = phyllo.lut(**ARGS, store=str(path), client=None, workers=2)
    return {n: ds[n].values for n in _store.SPECTRA + _store.DERIVED}


def same(ds, ref):
    for n, v in ref.items():
        np.testing.assert_array_equal(ds[n].values, v, err_msg=n)


def test_the_cluster_table_is_the_local_one_bit_for_bit(cluster, local, tmp_path):
    address, _ = cluster
    ds = phyllo.lut(**ARGS, store=str(tmp_path / "c.zarr"), client=address)
    assert ds.attrs["chunks_computed"] == CHUNKS
    same(ds, local)
    assert np.all(np.isfinite(ds["reflectance"].values))


def done(path) -> int:
    import zarr

    g = zarr.open_group(str(path), mode="r", use_consolidated=False)
    return int(g["chunk_done"][:].sum())


def test_a_worker_killed_mid_run_changes_nothing(cluster, local, tmp_path):
    address, procs = cluster
    extra = worker(address, "doomed")
    procs.append(extra)
    path = tmp_path / "k.zarr"
    with distributed.Client(address) as c:
        c.wait_for_workers(3, timeout=30)
        doomed = next(
            a for a, w in c.scheduler_info()["workers"].items() if w["name"] == "doomed"
        )
        result = {}

        def run():
            result["ds"] = phyllo.lut(**ARGS, store=str(path), client=c)

        t = threading.Thread(target=run)
        t.start()
        # Kill the third worker while it holds a chunk and the run is unfinished.
        killed_busy = False
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and t.is_alive():
            if c.processing(workers=[doomed]).get(doomed):
                killed_busy = os.path.exists(path) and done(path) < CHUNKS
                os.kill(extra.pid, signal.SIGKILL)
                break
            time.sleep(0.01)
        t.join(timeout=120)
    extra.wait()
    assert killed_busy, "the doomed worker never held a chunk mid-run"
    same(result["ds"], local)


def test_a_run_killed_mid_way_resumes_computing_only_the_missing_chunks(
    cluster, local, tmp_path
):
    address, _ = cluster
    path = tmp_path / "r.zarr"
    cli = [sys.executable, "-m", "phyllo.lut", "--model", "abmb"]
    cli += ["--vary", ",".join(f"{k}={a}:{b}" for k, (a, b) in ARGS["vary"].items())]
    cli += ["--samples", "480", "--side", "both", "--wavelengths", "400:2500:50"]
    cli += ["--chunk", "40", "--no-table", "--scheduler", address, "--out", str(path)]
    p = subprocess.Popen(cli, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        if os.path.exists(path) and done(path) >= 3:
            break
        time.sleep(0.02)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    # Chunks the workers were running still land (a thread is not interrupted): wait
    # until no worker executes anything.
    with distributed.Client(address) as c:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            busy = c.run(lambda dask_worker: len(dask_worker.state.executing))
            if not any(busy.values()):
                break
            time.sleep(0.05)
    before = done(path)
    assert 3 <= before < CHUNKS, before
    r = subprocess.run(cli, check=False, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert f"computed {CHUNKS - before} of {CHUNKS} chunks" in r.stdout, r.stdout
    ds = xr.open_zarr(path)
    same(ds, local)
    # An interrupted creation leaves no store, only a partial folder beside it.
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".r.zarr.partial")]
