"""One chunk of a look-up table, as a Dask task: its leaves' spectra from the Rust
core (the GIL released), written into the chunk's region of the store.

A worker prepares each geometry once (:func:`phyllo.prepare`, with the exact
solver's optical-depth table where the model has one absorbing layer) and keeps it
for every later chunk. A leaf whose geometry differs from the base leaf's (a varied
refractive index or lobe) is solved fresh. Every value depends on its leaf alone
(and, for the analog estimator, on the seed and its sample index), so a chunk's
bytes are the same on any worker, in any order, computed once or again.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from phyllo import _phyllo
from phyllo.invert._params import derived as derived_contents
from phyllo.lut import _store
from phyllo.spectrophotometer import spectrum

#: Prepared geometries of this process, by their settings' JSON (shared by a
#: worker's threads).
_PREPARED: dict[str, Any] = {}
_PREPARING = threading.Lock()

#: Threads of the Rust core per task: a worker runs as many tasks at once as it has
#: threads, each on one.
_THREADS = 1


def _prepared(spec: Mapping[str, Any], base: _phyllo.Leaf) -> Any:
    key = json.dumps(spec, sort_keys=True)
    with _PREPARING:
        return _PREPARED.get(key) or _prepare(key, spec, base)


def _prepare(key: str, spec: Mapping[str, Any], base: _phyllo.Leaf) -> Any:
    raw = _phyllo.prepare(
        base,
        side=spec["side"],
        incidence_deg=spec["incidence_deg"],
        source=spec["source"],
        wavelengths_nm=spec["wavelengths_nm"],
        grid=spec["grid"],
        threads=_THREADS,
        table=spec["table"],
    )
    _PREPARED[key] = raw
    return raw


def _leaves(
    base: _phyllo.Leaf, columns: Mapping[str, np.ndarray], n: int
) -> list[_phyllo.Leaf]:
    keys = list(columns)
    return [base.replace(**{k: float(columns[k][i]) for k in keys}) for i in range(n)]


def _exact(spec: Mapping[str, Any], base: _phyllo.Leaf, leaves: list[Any]) -> dict:
    p = _prepared(spec, base)
    try:
        out = p.spectra(leaves)
        return {k: np.asarray(out[k]) for k in _store.SPECTRA}
    except ValueError as e:
        if "prepared geometry" not in str(e):
            raise
    # Some leaves have another geometry: each alone, fresh where it must be.
    rows: dict[str, list[np.ndarray]] = {k: [] for k in _store.SPECTRA}
    for leaf in leaves:
        try:
            res = p.spectra([leaf])
            arrays = {k: np.asarray(res[k][0]) for k in _store.SPECTRA}
        except ValueError as e:
            if "prepared geometry" not in str(e):
                raise
            s = spectrum(
                leaf,
                side=spec["side"],
                wavelengths_nm=spec["wavelengths_nm"],
                incidence_deg=spec["incidence_deg"],
                source=spec["source"],
                estimator="exact",
                grid=spec["grid"],
                threads=_THREADS,
            )
            arrays = _side_arrays(s, spec["sides"])
        for k in _store.SPECTRA:
            rows[k].append(arrays[k])
    return {k: np.stack(v) for k, v in rows.items()}


def _side_arrays(s: Any, sides: list[str]) -> dict[str, np.ndarray]:
    return {
        k: np.stack([getattr(s[side], k) for side in sides]) for k in _store.SPECTRA
    }


def sample_seed(seed: int, sample: int) -> int:
    """The analog estimator's seed of one sample: from ``numpy``'s
    ``SeedSequence((seed, sample))``, so that samples are independent streams."""
    ss = np.random.SeedSequence([seed, sample])
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def _analog(spec: Mapping[str, Any], leaves: list[Any], start: int) -> dict:
    rows: dict[str, list[np.ndarray]] = {k: [] for k in _store.SPECTRA}
    for i, leaf in enumerate(leaves):
        s = spectrum(
            leaf,
            side=spec["side"],
            wavelengths_nm=spec["wavelengths_nm"],
            incidence_deg=spec["incidence_deg"],
            source=spec["source"],
            estimator="analog",
            tolerance=spec["tolerance"],
            seed=sample_seed(spec["seed"], start + i),
            threads=_THREADS,
        )
        arrays = _side_arrays(s, spec["sides"])
        for k in _store.SPECTRA:
            rows[k].append(arrays[k])
    return {k: np.stack(v) for k, v in rows.items()}


def compute_chunk(
    store: str,
    c: int,
    start: int,
    spec: Mapping[str, Any],
    columns: Mapping[str, np.ndarray],
) -> tuple[int, float, float, float]:
    """Compute chunk ``c`` (samples ``start`` on, the varied parameters' ``columns``)
    and write it into ``store`` with its completion record; returns ``(c, seconds,
    seconds of it writing, processor seconds)``."""
    t0, cpu0 = time.perf_counter(), time.process_time()
    base = _phyllo.Leaf(**spec["base"])
    n = len(next(iter(columns.values())))
    leaves = _leaves(base, columns, n)
    if spec["estimator"] == "exact":
        arrays = _exact(spec, base, leaves)
    else:
        arrays = _analog(spec, leaves, start)
    contents = [derived_contents(leaf) for leaf in leaves]
    derived = {
        k: np.array(
            [np.nan if d[k] is None else d[k] for d in contents], dtype=np.float64
        )
        for k in _store.DERIVED
    }
    t1 = time.perf_counter()
    _store.write_chunk(store, c, start, arrays, derived)
    t2 = time.perf_counter()
    return c, t2 - t0, t2 - t1, time.process_time() - cpu0
