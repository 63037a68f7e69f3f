"""Measure phyllo.lut's goals (a developer's tool; numbers go in BENCHMARKS.md).

    .venv/bin/python scripts/bench_lut.py [--samples 100000] [--out DIR]

1. The exact solver per leaf on a prepared geometry, one thread, leaf by leaf and
   from the optical-depth table, side by side: ABM-B (soybean-0219, both sides, 421
   wavelengths 400-2500 nm) and abm97 (soybean-1997, both sides, 301 wavelengths
   400-700 nm), with the largest difference between the two.
2. The goal tables: ABM-B pigments and water (thickness) varied, and abm97 chlorophyll
   and mesophyll thickness, SAMPLES leaves each on a LocalCluster of 2 workers: wall
   time, the store's size, the per-chunk seconds and the write rate.
3. Scaling: the ABM-B goal table (SCALING leaves, default SAMPLES) on 1 worker and on
   2, the client and the workers warmed first, as a running cluster is: on
   ``phyllo.lut``'s own local cluster (``workers`` threads in one process, what
   ``phyllo lut --workers N`` runs) and on worker processes of one thread each (a
   cluster's layout).

    .venv/bin/python scripts/bench_lut.py --scaling-only [--scaling-samples 20000]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import subprocess
import time

import numpy as np

import phyllo

ABMB_VARY = {
    "chlorophyll_a_g_cm3": (0.001, 0.006),
    "chlorophyll_b_g_cm3": (0.0003, 0.002),
    "carotenoids_g_cm3": (0.0002, 0.002),
    "thickness_m": (1e-4, 4e-4),
}
ABM97_VARY = {
    "chlorophyll_ug_cm2": (5.0, 80.0),
    "mesophyll_thickness_cm": (0.004, 0.012),
}
ABMB_WL = np.arange(400.0, 2501.0, 5.0)
ABM97_WL = np.arange(400.0, 701.0, 1.0)


def size_mb(path: str) -> float:
    total = 0
    for root, _, files in os.walk(path):
        total += sum(os.path.getsize(os.path.join(root, f)) for f in files)
    return total / 1e6


def per_leaf(preset: str, wl: np.ndarray, vary: dict, n: int) -> dict:
    base = phyllo.Leaf.preset(preset)
    rng = np.random.default_rng(1)
    leaves = [
        base.replace(**{k: float(rng.uniform(*v)) for k, v in vary.items()})
        for _ in range(n)
    ]
    out = {}
    for table in (False, True):
        t0 = time.perf_counter()
        p = phyllo.prepare(base, side="both", wavelengths_nm=wl, threads=1, table=table)
        prep = time.perf_counter() - t0
        t0 = time.perf_counter()
        s = p.spectra(leaves)
        first = time.perf_counter() - t0
        if table:
            # The first pass also solved the table's nodes those leaves need.
            t0 = time.perf_counter()
            s = p.spectra(leaves)
            prep += first - (time.perf_counter() - t0)
            first = time.perf_counter() - t0
        out[table] = (prep, 1e3 * first / n, s)
    diff = max(
        float(np.max(np.abs(out[True][2][q] - out[False][2][q])))
        for q in ("reflectance", "transmittance")
    )
    ratio = float(
        np.max(
            np.abs(out[True][2]["reflectance"] - out[False][2]["reflectance"])
            / out[False][2]["reflectance_se"]
        )
    )
    return {
        "exact_ms": out[False][1],
        "table_ms": out[True][1],
        "prepare_s": out[False][0],
        "tabulate_s": out[True][0],
        "max_diff": diff,
        "max_diff_over_se": ratio,
    }


def table_run(
    model: str,
    vary: dict,
    wl,
    samples: int,
    workers: int,
    path: str,
    processes: bool = True,
):
    """One table on ``workers`` worker processes of one thread each (a cluster's
    layout), or with ``processes=False`` on ``phyllo.lut``'s own local cluster
    (``client=None``: ``workers`` threads in this process, ``phyllo lut --workers``)."""
    shutil.rmtree(path, ignore_errors=True)
    from distributed import Client, LocalCluster

    # Warm this process (imports) before the clock starts, as a session that has
    # made a table before is.
    __import__("phyllo.lut._compute")
    __import__("xarray")
    __import__("scipy.stats.qmc")
    cluster = client = None
    if processes:
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        )
        client = Client(cluster)
        # Warm the workers too, as a running cluster's are.
        client.run(lambda: __import__("phyllo.lut._compute"))
    try:
        t0 = time.perf_counter()
        ds = phyllo.lut(
            model,
            vary=vary,
            samples=samples,
            sides="both",
            wavelengths_nm=wl,
            client=client,
            workers=None if processes else workers,
            store=path,
            chunk=2000,
        )
        wall = time.perf_counter() - t0
    finally:
        if client is not None:
            client.close()
            cluster.close()
    return wall, size_mb(path), ds


def chunk_costs(path: str, model: str, vary: dict, wl, samples: int) -> tuple:
    """One chunk of 2000 in this process (its solve and its write apart)."""
    from phyllo.lut import _compute, _store

    base = phyllo.Leaf.preset("soybean-0219" if model == "abmb" else "soybean-1997")
    spec = {
        "base": base.to_dict(),
        "side": "both",
        "sides": ["adaxial", "abaxial"],
        "wavelengths_nm": [float(x) for x in wl],
        "estimator": "exact",
        "incidence_deg": 8.0,
        "source": "disk",
        "grid": None,
        "table": True,
        "tolerance": None,
        "seed": 0,
    }
    rng = np.random.default_rng(2)
    cols = {k: rng.uniform(*v, size=2000) for k, v in vary.items()}
    leaves = _compute._leaves(base, cols, 2000)
    _compute._exact(spec, base, leaves[:10])  # prepare once
    t0 = time.perf_counter()
    arrays = _compute._exact(spec, base, leaves)
    solve = time.perf_counter() - t0
    derived = {k: np.zeros(2000) for k in _store.DERIVED}
    t0 = time.perf_counter()
    _store.write_chunk(path, 0, 0, arrays, derived)
    write = time.perf_counter() - t0
    return solve, write


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--per-leaf-only", action="store_true")
    ap.add_argument("--out", default="/tmp/phyllo-bench-lut")
    ap.add_argument("--scaling-only", action="store_true")
    ap.add_argument("--scaling-samples", type=int, default=None)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    cpu = subprocess.run(
        ["lscpu"], capture_output=True, text=True, check=False
    ).stdout.splitlines()
    model_name = next(
        (l.split(":", 1)[1].strip() for l in cpu if "Model name" in l), "?"
    )
    print(
        f"# phyllo.lut benchmark, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
    )
    print(f"machine: {model_name}, {os.cpu_count()} cores, {platform.python_version()}")
    for name, preset, wl, vary in (
        ("ABM-B", "soybean-0219", ABMB_WL, ABMB_VARY),
        ("abm97", "soybean-1997", ABM97_WL, ABM97_VARY),
    ):
        r = per_leaf(preset, wl, vary, 200)
        print(
            f"{name} per leaf (1 thread, both sides, {len(wl)} wl): exact "
            f"{r['exact_ms']:.2f} ms, table {r['table_ms']:.3f} ms "
            f"({r['exact_ms'] / r['table_ms']:.0f}x); prepare {r['prepare_s']:.2f} s, "
            f"with the nodes these leaves need {r['tabulate_s']:.2f} s; max |diff| "
            f"{r['max_diff']:.1e} "
            f"= {r['max_diff_over_se']:.1e} of the reported error"
        )
    if args.per_leaf_only:
        return
    n = args.samples
    goal_tables = (
        ("abmb", ABMB_VARY, ABMB_WL),
        ("abm97", ABM97_VARY, ABM97_WL),
    )
    for model, vary, wl in () if args.scaling_only else goal_tables:
        path = os.path.join(args.out, f"{model}.zarr")
        wall, mb, ds = table_run(model, vary, wl, n, 2, path)
        solve, write = chunk_costs(path, model, vary, wl, n)
        per_chunk_mb = mb / ds.sizes["chunk"]
        print(
            f"{model}: {n} leaves x 2 sides x {len(wl)} wl on 2 workers: {wall:.1f} s "
            f"({1e3 * wall / n:.2f} ms/leaf wall); store {mb:.1f} MB; one chunk of 2000: "
            f"solve {solve:.2f} s, write {write:.3f} s ({per_chunk_mb / write:.0f} MB/s "
            f"compressed, {2000 * 2 * len(wl) * 4 * 4 / 1e6 / write:.0f} MB/s raw)"
        )
        shutil.rmtree(path, ignore_errors=True)
    m = args.scaling_samples or n
    for processes in (False, True):
        layout = (
            "worker processes" if processes else "threads of phyllo.lut's own cluster"
        )
        walls = {}
        for w in (1, 2):
            path = os.path.join(args.out, f"scale{w}.zarr")
            walls[w], _, ds = table_run(
                "abmb", ABMB_VARY, ABMB_WL, m, w, path, processes=processes
            )
            cs = np.asarray(ds.attrs["chunk_seconds"])
            ws = np.asarray(ds.attrs["chunk_write_seconds"])
            line = (
                f"  {w} {layout}: {walls[w]:.1f} s; {cs.size} chunks, {cs.sum():.1f} s "
                f"in all (first {cs[0]:.2f} s, median {np.median(cs):.2f} s, of it "
                f"writing {np.median(ws):.2f} s"
            )
            if processes:
                # Per chunk, its worker's processor time (with threads, the
                # process's, which the other thread's chunk shares).
                cpu = np.asarray(ds.attrs["chunk_cpu_seconds"])
                line += f"; processor time median {np.median(cpu):.2f} s"
            print(line + ")", flush=True)
            shutil.rmtree(path, ignore_errors=True)
        print(
            f"scaling, ABM-B {m} leaves on {layout}: 1: {walls[1]:.1f} s, 2: "
            f"{walls[2]:.1f} s: {walls[1] / walls[2]:.2f}x",
            flush=True,
        )


if __name__ == "__main__":
    main()
