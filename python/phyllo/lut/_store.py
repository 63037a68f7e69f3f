"""The look-up table's Zarr store: its layout, its creation (whole or not at all), the
identity of the call that made it, and the per-chunk completion record.

Layout (``LAYOUT``, format version 1; Zarr format 2 with consolidated metadata,
opened by ``xarray.open_zarr``):

- coordinates ``sample`` (0..N-1), ``side`` (``"adaxial"``/``"abaxial"``),
  ``wavelength_nm`` (float64);
- ``reflectance``, ``transmittance``, ``reflectance_se``, ``transmittance_se``:
  float32 over ``(sample, side, wavelength_nm)``, chunked by the run's ``chunk``
  samples, NaN until computed;
- every leaf parameter of the model (varied and fixed) as float64 over ``sample``
  (``sieve`` as bool, ``chlorophyll_sac`` as text, an absent optional one NaN),
  written at creation;
- the per-area contents of :func:`phyllo.invert` (``chlorophyll_ab_ug_cm2``,
  ``carotenoids_ug_cm2``, ``water_cm``, ``dry_matter_g_cm2``; NaN where the model
  has no such absorber), float64 over ``sample``, written with the spectra;
- ``chunk_done``: uint8 over ``chunk`` (one Zarr chunk each), set to 1 after that
  chunk's spectra are written: the completion record;
- attributes: ``phyllo_version``, ``model``, ``instrument`` (JSON), ``sampler``,
  ``seed``, ``samples``, ``vary`` and ``fixed`` (JSON), ``estimator``, ``command``,
  ``layout``, ``precision`` and ``phyllo_call`` (the JSON identity a re-run must
  match).

Precision (attribute ``precision``): reflectance and transmittance are kept to the
nearest multiple of 2^-15 (3.05e-5; each value within 1.53e-5 of the solver's),
stored as 16-bit integers (``numcodecs.FixedScaleOffset``) differenced along the
wavelengths (``Delta``) and compressed (zstd, :func:`_compressor`), and read back as
float32. That is a quarter of the exact solver's own discretisation error on ABM-B's
default grid (its spectra are within 6e-5 of a grid four times finer), a sixtieth of
a spectrophotometer's 1e-3 and of the paper's +-0.001: enough for retrieval and
emulators, and it keeps 100,000 x 2 x 421 spectra under 200 MB. Standard errors keep
3 bits of float32 mantissa (each within 6% of its value): an error estimate needs
no more.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from phyllo._errors import bad_input

# Zarr pads the last chunk of a table with the fill value (NaN) before the
# 16-bit quantiser sees it; those padding values are never read.
warnings.filterwarnings(
    "ignore",
    message="invalid value encountered in cast",
    category=RuntimeWarning,
    module="numcodecs.fixedscaleoffset",
)

#: The layout's format version (attribute ``layout``).
LAYOUT = 1

#: The spectra's variables, over ``(sample, side, wavelength_nm)``.
SPECTRA = ("reflectance", "transmittance", "reflectance_se", "transmittance_se")

#: The quantum of reflectance and transmittance in the store.
SCALE = 2**15

#: Mantissa bits kept of the standard errors' float32 (of 23).
SE_BITS = 3

#: The per-area contents written with the spectra (see :func:`phyllo.invert`).
DERIVED = (
    "chlorophyll_ab_ug_cm2",
    "carotenoids_ug_cm2",
    "water_cm",
    "dry_matter_g_cm2",
)


def rounded(x: np.ndarray, keep: int) -> np.ndarray:
    """``x`` as float32 rounded to ``keep`` mantissa bits (round half to even on the
    bits dropped), NaN and infinities kept: a deterministic function of the value."""
    a = np.ascontiguousarray(x, dtype=np.float32)
    drop = 23 - keep
    if drop <= 0:
        return a
    bits = a.view(np.uint32)
    half = np.uint32((1 << (drop - 1)) - 1)
    odd = (bits >> np.uint32(drop)) & np.uint32(1)
    mask = np.uint32((0xFFFFFFFF << drop) & 0xFFFFFFFF)
    out = ((bits + half + odd) & mask).view(np.float32)
    return np.where(np.isfinite(a), out, a)


#: Blosc's block, bytes: a chunk's variable (3.4 MB of 16-bit spectra for 2000
#: ABM-B leaves) in one or two blocks, which zstd compresses a third smaller than
#: Blosc's own choice of block, at the same cost.
BLOCK_BYTES = 1 << 22


def _compressor() -> Any:
    """zstd at level 2 on blocks of :data:`BLOCK_BYTES`. On one chunk of the ABM-B
    goal table: 2.37 MB in 33 ms, against 2.99 MB in 162 ms at level 5 on Blosc's
    default blocks (7x slower still in a Dask worker process, whose
    ``MALLOC_TRIM_THRESHOLD_`` makes zstd map its working memory afresh for every
    block)."""
    from numcodecs import Blosc

    return Blosc(cname="zstd", clevel=2, shuffle=Blosc.SHUFFLE, blocksize=BLOCK_BYTES)


def _filters(name: str) -> list[Any]:
    """The Zarr filters of spectrum variable ``name``."""
    if name.endswith("_se"):
        return []
    from numcodecs import Delta, FixedScaleOffset

    return [
        FixedScaleOffset(offset=0, scale=SCALE, dtype="<f4", astype="<u2"),
        Delta(dtype="<u2"),
    ]


def as_stored(x: np.ndarray, name: str) -> np.ndarray:
    """``x`` as spectrum variable ``name`` holds it: what reading it back gives."""
    a = np.ascontiguousarray(x, dtype=np.float32)
    if name.endswith("_se"):
        return rounded(a, SE_BITS)
    filters = _filters(name)
    b = a
    for f in filters:
        b = f.encode(b)
    for f in reversed(filters):
        b = f.decode(b)
    return np.asarray(b).reshape(a.shape).view(np.float32)


def is_local(store: str) -> bool:
    """Whether ``store`` is a local path (not an fsspec URL such as ``s3://``)."""
    return "://" not in store


def exists(store: str) -> bool:
    if is_local(store):
        return os.path.exists(store)
    import zarr

    try:
        zarr.open_group(store, mode="r")
    except Exception:  # noqa: BLE001 - no readable group is no store
        return False
    return True


def read_attrs(store: str) -> dict[str, Any]:
    """The store's attributes; ``ValueError`` if it is no phyllo look-up table."""
    import zarr

    try:
        g = zarr.open_group(store, mode="r")
        attrs = dict(g.attrs)
    except Exception as e:  # noqa: BLE001 - any reason is the same refusal
        raise bad_input(
            f"invalid store: {store} exists and is not a Zarr store "
            f"({type(e).__name__}; allowed: a phyllo look-up table or a new path)"
        ) from None
    if "phyllo_call" not in attrs:
        raise bad_input(
            f"invalid store: {store} exists and is not a phyllo look-up table "
            "(allowed: a new path, or a table made by the same call)"
        )
    return attrs


def check_same_call(store: str, call: Mapping[str, Any]) -> None:
    """Refuse a store made by another call, naming the first setting that differs."""
    made = json.loads(read_attrs(store)["phyllo_call"])
    if made == json.loads(json.dumps(call)):
        return
    keys = list(call) + [k for k in made if k not in call]
    diff = next((k for k in keys if made.get(k) != call.get(k)), "?")
    raise bad_input(
        f"invalid store: {store} was made by another call (its {diff} is "
        f"{json.dumps(made.get(diff))[:60]}; allowed: the same call to resume it, or "
        "a new path)"
    )


def create(
    store: str,
    *,
    sides: list[str],
    wavelengths_nm: np.ndarray,
    parameters: Mapping[str, np.ndarray],
    chunk: int,
    attrs: Mapping[str, Any],
) -> None:
    """Create the empty table at ``store``: coordinates, parameters, NaN spectra and
    a clear completion record. A local store is made beside its path and renamed
    into place, so that a run killed meanwhile leaves no store (only a
    ``.NAME.partial-*`` folder beside it); a remote one gets its identity attributes
    last."""
    import dask.array as da
    import xarray as xr

    n = len(next(iter(parameters.values())))
    shape = (n, len(sides), len(wavelengths_nm))
    chunks = (chunk, len(sides), len(wavelengths_nm))
    nchunks = -(-n // chunk)
    data = {
        name: (
            ("sample", "side", "wavelength_nm"),
            da.full(shape, np.nan, dtype=np.float32, chunks=chunks),
        )
        for name in SPECTRA
    }
    for name in DERIVED:
        data[name] = (("sample",), da.full((n,), np.nan, chunks=(chunk,)))
    for key, v in parameters.items():
        data[key] = (("sample",), np.asarray(v))
    data["chunk_done"] = (("chunk",), da.zeros((nchunks,), dtype=np.uint8, chunks=1))
    ds = xr.Dataset(
        data,
        coords={
            "sample": np.arange(n, dtype=np.int64),
            "side": np.array(sides, dtype=object).astype(str),
            "wavelength_nm": np.asarray(wavelengths_nm, dtype=np.float64),
        },
    )
    encoding: dict[str, Any] = {
        name: {
            "chunks": chunks,
            "compressors": [_compressor()],
            "filters": _filters(name),
            "_FillValue": np.nan,
        }
        for name in SPECTRA
    }
    for name in DERIVED:
        encoding[name] = {"chunks": (chunk,), "_FillValue": np.nan}
    for key in parameters:
        encoding[key] = {"chunks": (chunk,)}
    encoding["chunk_done"] = {"chunks": (1,)}
    encoding["sample"] = {"chunks": (chunk,)}
    if is_local(store):
        parent = os.path.dirname(os.path.abspath(store))
        tmp = os.path.join(
            parent, f".{os.path.basename(store)}.partial-{uuid.uuid4().hex[:8]}"
        )
        try:
            ds.attrs.update(attrs)
            ds.to_zarr(tmp, mode="w-", compute=False, zarr_format=2, encoding=encoding)
            os.rename(tmp, store)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    else:
        ds.to_zarr(store, mode="w-", compute=False, zarr_format=2, encoding=encoding)
        import zarr

        zarr.open_group(store, mode="r+").attrs.update(dict(attrs))
        zarr.consolidate_metadata(store)


def missing_chunks(store: str) -> list[int]:
    """The chunks without a completion record."""
    import zarr

    done = zarr.open_group(store, mode="r")["chunk_done"][:]
    return [int(i) for i in np.flatnonzero(done == 0)]


def write_chunk(
    store: str,
    c: int,
    start: int,
    spectra: Mapping[str, np.ndarray],
    derived: Mapping[str, np.ndarray],
) -> None:
    """Write chunk ``c`` (samples from ``start``): its spectra (their standard errors
    rounded to :data:`SE_BITS`; the store's filters quantise the others) and its
    contents, then its completion record."""
    import zarr

    g = zarr.open_group(store, mode="r+", use_consolidated=False)
    for name in SPECTRA:
        x = np.asarray(spectra[name], dtype=np.float32)
        if name.endswith("_se"):
            x = rounded(x, SE_BITS)
        g[name][start : start + len(x)] = x
    for name in DERIVED:
        x = np.asarray(derived[name], dtype=np.float64)
        g[name][start : start + len(x)] = x
    g["chunk_done"][c] = 1
