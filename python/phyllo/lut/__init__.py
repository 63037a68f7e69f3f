"""Look-up tables of leaf spectra on Dask: :func:`lut` makes one, :func:`lut_retrieve`
reads leaf parameters off one for many measured spectra.

>>> import phyllo
>>> table = phyllo.lut(  # doctest: +SKIP
...     "abm97", vary={"chlorophyll_ug_cm2": (5.0, 80.0)}, samples=512,
...     wavelengths_nm=range(400, 701, 10), store="abm97.zarr")
>>> fit = phyllo.lut_retrieve(table, measured, k=10)  # doctest: +SKIP

A table is a Zarr store (layout: :mod:`phyllo.lut._store`) that ``xarray.open_zarr``
opens: ``reflectance``, ``transmittance`` and their ``*_se`` over ``(sample, side,
wavelength_nm)``, every leaf parameter and the per-area contents of
:func:`phyllo.invert` over ``sample``, and the call's provenance as attributes.

Samples come from ``scipy.stats.qmc`` (Sobol, Latin hypercube), independent uniforms
or a full grid, keyed by the seed. Chunks of samples are Dask tasks that call the
Rust core (the exact solver by default, the GIL released) and write their region of
the store, then a completion record: re-running the same call on an existing store
computes only the chunks without one, a store made by another call is refused, a
worker lost mid-run is replaced by Dask rescheduling its tasks, and the values are
the same bits whether computed locally, on a cluster or resumed.

The exact solver's values come from its optical-depth table (``table=True``, the
default) where the model has one absorbing layer (``abm97``, ``abmb``): within 3e-8
and a tenth of the solver's own reported error of fresh solves (see
``crates/phyllo-core/src/exact/depth.rs``); ``table=False`` solves each leaf.
From the shell: ``phyllo lut`` (``python -m phyllo.lut --help``).
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from phyllo import _phyllo
from phyllo._errors import bad_input
from phyllo._utils import model_preset
from phyllo.lut import _sampling, _store
from phyllo.lut._retrieve import lut_retrieve

__all__ = ["LAYOUT", "SAMPLERS", "lut", "lut_retrieve"]

#: The store layout's format version.
LAYOUT = _store.LAYOUT

#: The samplers.
SAMPLERS = _sampling.SAMPLERS

#: The default samples per chunk (one Dask task each).
DEFAULT_CHUNK = 2000

#: Seconds to reach a scheduler before refusing its address.
CONNECT_TIMEOUT_S = 4


def _sides(side: str | Sequence[str] | None) -> tuple[str, list[str]]:
    if side is None:
        side = "adaxial"
    if isinstance(side, str):
        if side == "both":
            return "both", ["adaxial", "abaxial"]
        if side in ("adaxial", "abaxial"):
            return side, [side]
    elif list(side) == ["adaxial", "abaxial"]:
        return "both", ["adaxial", "abaxial"]
    elif len(list(side)) == 1 and next(iter(side)) in ("adaxial", "abaxial"):
        return next(iter(side)), list(side)
    raise bad_input(f"invalid sides: {side!r} (allowed: adaxial, abaxial or both)")


def _int(value: Any, what: str, lo: int, allowed: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise bad_input(f"invalid {what}: {value!r} (allowed: {allowed})")
    if value < lo:
        raise bad_input(f"invalid {what}: {value} (allowed: {allowed})")
    return int(value)


def _base_leaf(model: str | None, base: Any, fixed: Mapping[str, Any]) -> _phyllo.Leaf:
    if base is None:
        if model is None:
            raise bad_input("invalid model: None (allowed: a model or a base leaf)")
        leaf = _phyllo.Leaf.preset(model_preset(model))
    elif isinstance(base, _phyllo.Leaf):
        leaf = base
    else:
        raise bad_input(f"invalid base: {type(base).__name__} (allowed: a phyllo.Leaf)")
    if model is not None and leaf.model != model:
        raise bad_input(
            f"invalid base: a {leaf.model} leaf (allowed: a {model} leaf, the model's)"
        )
    if fixed:
        leaf = leaf.replace(**dict(fixed))
    return leaf


def _wavelengths(leaf: _phyllo.Leaf, wavelengths_nm: Any) -> np.ndarray:
    if wavelengths_nm is None:
        return np.asarray(leaf.default_wavelengths_nm(), dtype=np.float64)
    try:
        w = np.asarray(list(np.atleast_1d(np.asarray(wavelengths_nm, dtype=float))))
    except (TypeError, ValueError):
        raise bad_input(
            f"invalid wavelengths_nm: {wavelengths_nm!r} (allowed: numbers, nm)"
        ) from None
    lo, hi = leaf.wavelength_range_nm
    if w.size == 0 or not np.all(np.isfinite(w)) or w.min() < lo or w.max() > hi:
        raise bad_input(
            f"invalid wavelengths_nm: {w.min() if w.size else '(none)'}-"
            f"{w.max() if w.size else ''} (allowed: {lo:g}-{hi:g} nm for {leaf.model})"
        )
    return w


class _Run:
    """A Dask client for a run: the caller's, one on a scheduler's address, or a
    ``LocalCluster`` sized to the machine; closed at the end where this made it."""

    def __init__(self, client: Any, workers: int | None) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ImportError(
                "phyllo.lut needs distributed, xarray, zarr and scipy: pip install "
                "'phyllo[lut]'"
            ) from None
        self.owned: list[Any] = []
        if client is None:
            import logging

            # Threads in this process: the core releases the GIL, and a script needs
            # no `if __name__ == "__main__":` guard as worker processes would.
            n = workers or os.cpu_count() or 1
            cluster = LocalCluster(
                n_workers=1,
                threads_per_worker=n,
                processes=False,
                dashboard_address=":0",
                silence_logs=logging.ERROR,
            )
            self.owned.append(cluster)
            self.client = Client(cluster)
            self.owned.insert(0, self.client)
        elif isinstance(client, str):
            try:
                self.client = Client(
                    client, timeout=CONNECT_TIMEOUT_S, set_as_default=False
                )
            except (OSError, TimeoutError, ValueError) as e:
                why = " ".join(str(e).split())[:80]
                raise bad_input(
                    f"invalid scheduler: {client} (unreachable within "
                    f"{CONNECT_TIMEOUT_S} s: {why}; allowed: a running Dask "
                    "scheduler's address, tcp://HOST:PORT)"
                ) from None
            self.owned.append(self.client)
        elif hasattr(client, "submit") and hasattr(client, "scheduler"):
            self.client = client
        else:
            raise bad_input(
                f"invalid client: {type(client).__name__} (allowed: None, a "
                "distributed.Client or a scheduler address)"
            )

    def close(self) -> None:
        for x in self.owned:
            with contextlib.suppress(Exception):
                x.close()


def _call(
    leaf: _phyllo.Leaf,
    varied: Sequence[_sampling.Varied],
    fixed: Mapping[str, Any],
    *,
    samples: int,
    sampler: str,
    seed: int,
    spec: Mapping[str, Any],
    chunk: int,
) -> dict[str, Any]:
    """The identity of a call: everything its values depend on."""
    return {
        "layout": LAYOUT,
        "phyllo_version": _phyllo.__version__,
        "model": leaf.model,
        "base": spec["base"],
        "vary": json.loads(_sampling.describe(varied)),
        "fixed": {k: fixed[k] for k in sorted(fixed)},
        "samples": samples,
        "sampler": sampler,
        "seed": seed,
        "chunk": chunk,
        **{k: spec[k] for k in sorted(spec) if k not in ("base",)},
    }


def lut(
    model: str | None = None,
    vary: Mapping[str, Any] | None = None,
    fixed: Mapping[str, Any] | None = None,
    base: _phyllo.Leaf | None = None,
    samples: int = 1000,
    sampler: str = "sobol",
    sides: str | Sequence[str] | None = "adaxial",
    wavelengths_nm: Any = None,
    estimator: str = "exact",
    seed: int = 0,
    client: Any = None,
    store: str | os.PathLike[str] = "lut.zarr",
    chunk: int | None = None,
    *,
    incidence_deg: float = 8.0,
    source: str = "disk",
    grid: int | None = None,
    table: bool = True,
    tolerance: float = 0.001,
    workers: int | None = None,
    progress: bool = False,
    command: str | None = None,
) -> Any:
    """A look-up table of ``samples`` leaves of ``model`` (or of ``base``'s), the
    parameters of ``vary`` drawn by ``sampler`` keyed by ``seed`` and those of
    ``fixed`` set, measured on ``sides`` at ``wavelengths_nm`` (default the model's
    grid) by ``estimator`` (``"exact"``, or ``"analog"`` to ``tolerance``), in the
    Zarr store ``store``, chunks of ``chunk`` samples (default 2000) computed on
    ``client`` (``None``: a ``LocalCluster`` in this process with ``workers``
    threads, default one per core; a ``distributed.Client``; or a scheduler's
    address). Returns the table
    as an ``xarray.Dataset`` (``xarray.open_zarr(store)``) whose in-memory attributes
    say what this call did: ``chunks_computed`` (the others were in the store
    already), ``seconds``, and per chunk computed ``chunk_seconds``,
    ``chunk_write_seconds`` and ``chunk_cpu_seconds``.

    ``vary`` maps a parameter to ``(lo, hi)`` (uniform), ``[values]`` or a frozen
    ``scipy.stats`` distribution (its quantiles at the sampler's uniforms); every
    drawn value must lie in the model's range (``phyllo._phyllo.parameters``). The
    grid sampler takes every listed value and about ``samples ** (1/d)`` points of
    each range, its size the product. Bad input raises a one-line ``ValueError``
    before any store is made or touched.
    """
    t0 = time.perf_counter()
    fixed = dict(fixed or {})
    leaf = _base_leaf(model, base, fixed)
    varied = _sampling.parse_vary(leaf.model, vary or {}, fixed)
    samples = _int(samples, "samples", 1, "an integer >= 1")
    seed = _int(seed, "seed", 0, "an integer >= 0")
    if sampler not in SAMPLERS:
        raise bad_input(
            f"invalid sampler: {sampler!r} (allowed: {', '.join(SAMPLERS)})"
        )
    if estimator not in ("exact", "analog"):
        raise bad_input(f"invalid estimator: {estimator!r} (allowed: exact or analog)")
    side, side_list = _sides(sides)
    w = _wavelengths(leaf, wavelengths_nm)
    draws = _sampling.draw(leaf.model, varied, samples, sampler, seed)
    n = len(next(iter(draws.values())))
    chunk = _int(
        DEFAULT_CHUNK if chunk is None else chunk, "chunk", 1, "an integer >= 1"
    )
    chunk = min(chunk, n)
    store = os.fspath(store)
    if not isinstance(table, bool):
        raise bad_input(f"invalid table: {table!r} (allowed: True or False)")
    spec: dict[str, Any] = {
        "base": leaf.to_dict(),
        "side": side,
        "sides": side_list,
        "wavelengths_nm": [float(x) for x in w],
        "estimator": estimator,
        "incidence_deg": float(incidence_deg),
        "source": source,
        "grid": grid,
        "table": table if estimator == "exact" else False,
        "tolerance": float(tolerance) if estimator == "analog" else None,
        "seed": seed,
    }
    # Refuse a bad instrument here, with the spectrophotometer's own message.
    probe = _phyllo.prepare(
        leaf,
        side=side,
        incidence_deg=incidence_deg,
        source=source,
        wavelengths_nm=w[:1],
        grid=grid,
        threads=1,
    )
    spec["grid_used"] = probe.grid
    call = _call(
        leaf,
        varied,
        fixed,
        samples=samples,
        sampler=sampler,
        seed=seed,
        spec=spec,
        chunk=chunk,
    )
    existing = _store.exists(store)
    if existing:
        _store.check_same_call(store, call)
    elif is_dir_missing(store):
        raise bad_input(
            f"invalid store: {store} (its folder does not exist; allowed: a path in "
            "an existing folder)"
        )
    if workers is not None:
        workers = _int(workers, "workers", 1, "an integer >= 1, or None")
    run = _Run(client, workers)
    try:
        if not existing:
            parameters = _parameter_columns(leaf, draws, n)
            _store.create(
                store,
                sides=side_list,
                wavelengths_nm=w,
                parameters=parameters,
                chunk=chunk,
                attrs=_attrs(call, leaf, spec, varied, fixed, command),
            )
        todo = _store.missing_chunks(store)
        futures = []
        for c in todo:
            a, b = c * chunk, min(n, (c + 1) * chunk)
            cols = {k: v[a:b] for k, v in draws.items()}
            futures.append(
                run.client.submit(
                    _compute_chunk,
                    store,
                    c,
                    a,
                    spec,
                    cols,
                    pure=False,
                    key=f"phyllo-lut-chunk-{c}-{os.getpid()}-{time.time_ns()}",
                )
            )
        if progress and futures:
            _progress(futures, len(todo), -(-n // chunk))
        costs = run.client.gather(futures)
    finally:
        run.close()
    left = _store.missing_chunks(store)
    if left:
        raise RuntimeError(
            f"lut: {len(left)} chunks of {store} were not completed; run again to "
            "finish them"
        )
    import xarray as xr

    ds = xr.open_zarr(store)
    ds.attrs["chunks_computed"] = len(todo)
    ds.attrs["seconds"] = time.perf_counter() - t0
    ds.attrs["chunk_seconds"] = [float(x[1]) for x in costs]
    ds.attrs["chunk_write_seconds"] = [float(x[2]) for x in costs]
    ds.attrs["chunk_cpu_seconds"] = [float(x[3]) for x in costs]
    return ds


def _compute_chunk(*args: Any) -> tuple[int, float, float, float]:
    from phyllo.lut._compute import compute_chunk

    return compute_chunk(*args)


def is_dir_missing(store: str) -> bool:
    if not _store.is_local(store):
        return False
    parent = os.path.dirname(os.path.abspath(store))
    return not os.path.isdir(parent)


def _parameter_columns(
    leaf: _phyllo.Leaf, draws: Mapping[str, np.ndarray], n: int
) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for k, v in leaf.to_dict().items():
        if k == "model":
            continue
        if k in draws:
            out[k] = np.asarray(draws[k], dtype=np.float64)
        elif isinstance(v, bool):
            out[k] = np.full(n, v, dtype=bool)
        elif isinstance(v, str):
            out[k] = np.full(n, v, dtype=object).astype(str)
        else:
            out[k] = np.full(n, np.nan if v is None else float(v), dtype=np.float64)
    return out


def _attrs(
    call: Mapping[str, Any],
    leaf: _phyllo.Leaf,
    spec: Mapping[str, Any],
    varied: Sequence[_sampling.Varied],
    fixed: Mapping[str, Any],
    command: str | None,
) -> dict[str, Any]:
    instrument = {
        "name": "spectrophotometer",
        "source": spec["source"],
        "incidence_deg": spec["incidence_deg"],
        "estimator": spec["estimator"],
        "grid": spec["grid_used"],
        "optical_depth_table": spec["table"],
        "tolerance": spec["tolerance"],
    }
    return {
        "phyllo_version": _phyllo.__version__,
        "model": leaf.model,
        "instrument": json.dumps(instrument),
        "sampler": call["sampler"],
        "seed": call["seed"],
        "samples": call["samples"],
        "vary": _sampling.describe(varied),
        "fixed": json.dumps(dict(fixed)),
        "base": json.dumps(spec["base"]),
        "estimator": spec["estimator"],
        "command": command or "phyllo.lut(...)",
        "layout": LAYOUT,
        "precision": (
            "reflectance and transmittance to the nearest multiple of 2^-15 "
            "(within 1.53e-5), standard errors to 3 mantissa bits (within 6%)"
        ),
        "phyllo_call": json.dumps(call),
    }


def _progress(futures: list[Any], todo: int, total: int) -> None:
    """A per-chunk progress line on stderr (a terminal only)."""
    if not sys.stderr.isatty():
        return
    from distributed import as_completed

    done = total - todo
    t0 = time.perf_counter()
    for _ in as_completed(futures):
        done += 1
        dt = time.perf_counter() - t0
        sys.stderr.write(f"\rphyllo lut: chunk {done}/{total} ({dt:.0f} s)")
        sys.stderr.flush()
    sys.stderr.write("\n")
