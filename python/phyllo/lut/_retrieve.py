"""Retrieval from a look-up table: for each measured spectrum, the ``k`` samples of
the table closest by RMS over the chosen wavelengths, and the median and spread of
their parameters.

The RMS of measured ``m`` against sample ``s`` over ``W`` values (wavelengths, and
the sides and quantities measured) is ``sqrt(sum_w (m_w - s_w)^2 / W)``, computed as
``|m|^2 - 2 m.s + |s|^2`` in float64, a block of spectra at a time; the ``k``
smallest are sorted (ties by sample index). The spread of a parameter is half the
distance between the 16th and 84th percentiles of the ``k`` values (one standard
deviation for a normal spread).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from phyllo._errors import bad_input

#: The measured quantities a table holds.
QUANTITIES = ("reflectance", "transmittance")

#: Measured spectra compared at once (bounds the distance matrix's memory).
_BLOCK = 256


def _open(table: Any) -> Any:
    import xarray as xr

    if isinstance(table, (str, os.PathLike)):
        try:
            return xr.open_zarr(os.fspath(table))
        except Exception as e:  # noqa: BLE001 - any reason to fail is the same refusal
            raise bad_input(
                f"invalid table: {os.fspath(table)} ({type(e).__name__}; allowed: a "
                "phyllo look-up table's store)"
            ) from None
    if isinstance(table, xr.Dataset) and "reflectance" in table:
        return table
    raise bad_input(
        f"invalid table: {type(table).__name__} (allowed: an xarray.Dataset from "
        "phyllo.lut or its store's path)"
    )


def _measured(measured: Any, quantity: str | None) -> Any:
    """The measured spectra as a Dataset of ``reflectance`` and/or ``transmittance``
    DataArrays with a ``wavelength_nm`` dimension."""
    import xarray as xr

    if isinstance(measured, xr.DataArray):
        q = quantity or measured.name or "reflectance"
        if q not in QUANTITIES:
            raise bad_input(
                f"invalid quantity: {q!r} (allowed: reflectance or transmittance)"
            )
        measured = measured.to_dataset(name=q)
    if not isinstance(measured, xr.Dataset):
        raise bad_input(
            f"invalid measured: {type(measured).__name__} (allowed: an "
            "xarray.DataArray or Dataset with a wavelength_nm dimension)"
        )
    names = [q for q in QUANTITIES if q in measured]
    if quantity is not None:
        names = [q for q in names if q == quantity]
    if not names:
        raise bad_input(
            "invalid measured: no reflectance or transmittance variable (allowed: "
            "a DataArray, or a Dataset holding either or both)"
        )
    for q in names:
        if "wavelength_nm" not in measured[q].dims:
            raise bad_input(
                f"invalid measured: {q} has dimensions {measured[q].dims} (allowed: "
                "one of them wavelength_nm)"
            )
    return measured[names]


def lut_retrieve(
    table: Any,
    measured: Any,
    k: int = 10,
    wavelengths_nm: Sequence[float] | None = None,
    side: str = "adaxial",
    quantity: str | None = None,
    parameters: Sequence[str] | None = None,
) -> Any:
    """The ``k`` samples of ``table`` (a :func:`phyllo.lut` Dataset or its store's
    path) closest to each spectrum of ``measured`` by RMS over ``wavelengths_nm``
    (default every measured wavelength, each of which the table must hold), on
    ``side``; ``measured`` is an ``xarray.DataArray`` (``quantity``: its name, or
    reflectance) or a Dataset of ``reflectance`` and/or ``transmittance``, with a
    ``wavelength_nm`` dimension and any others (an image's ``y``, ``x``), numpy- or
    Dask-backed (then computed chunk by chunk).

    Returns an ``xarray.Dataset`` over the measured dimensions but ``wavelength_nm``:
    ``sample`` and ``rms`` over a new dimension ``rank`` (``k``, best first), and for
    each of ``parameters`` (default the varied ones and the per-area contents) its
    median over the ``k`` (``KEY``) and spread (``KEY_spread``, half the 16-84
    percentile range). A spectrum with a value missing (NaN) gets ``sample`` -1 and
    NaN for the rest."""
    import xarray as xr

    ds = _open(table)
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise bad_input(f"invalid k: {k!r} (allowed: an integer >= 1)")
    n = ds.sizes["sample"]
    if k > n:
        raise bad_input(f"invalid k: {k} (allowed: at most the table's {n} samples)")
    sides = [str(s) for s in ds["side"].values]
    if side not in sides:
        raise bad_input(
            f"invalid side: {side!r} (allowed: the table's {', '.join(sides)})"
        )
    m = _measured(measured, quantity)
    if wavelengths_nm is None:
        wl = np.asarray(m["wavelength_nm"].values, dtype=np.float64)
    else:
        wl = np.asarray(list(wavelengths_nm), dtype=np.float64)
    have = np.asarray(ds["wavelength_nm"].values)
    missing = [w for w in wl if not np.any(have == w)]
    if missing or wl.size == 0:
        raise bad_input(
            f"invalid wavelengths_nm: {missing[0] if missing else '(none)'} "
            "(allowed: wavelengths the table holds)"
        )
    try:
        m = m.sel(wavelength_nm=wl)
    except KeyError:
        raise bad_input(
            "invalid measured: it lacks some of wavelengths_nm (allowed: every "
            "wavelength compared measured)"
        ) from None
    names = list(m.data_vars)
    ref = np.concatenate(
        [
            np.asarray(ds[q].sel(side=side, wavelength_nm=wl).values, dtype=np.float64)
            for q in names
        ],
        axis=1,
    )
    ref_sq = np.einsum("ij,ij->i", ref, ref)
    if parameters is None:
        vary = ds.attrs.get("vary")
        import json

        keys = list(json.loads(vary)) if vary else []
        keys += [
            d
            for d in (
                "chlorophyll_ab_ug_cm2",
                "carotenoids_ug_cm2",
                "water_cm",
                "dry_matter_g_cm2",
            )
            if d in ds
        ]
    else:
        keys = list(parameters)
        for key in keys:
            if key not in ds or ds[key].dims != ("sample",):
                raise bad_input(
                    f"invalid parameters: {key!r} (allowed: the table's variables "
                    "over sample)"
                )
    values = (
        np.stack([np.asarray(ds[key].values, dtype=np.float64) for key in keys], axis=1)
        if keys
        else np.zeros((n, 0))
    )
    # One array of the measured values, (..., W), wavelengths innermost per quantity.
    stacked = xr.concat([m[q].rename({"wavelength_nm": "_w"}) for q in names], dim="_w")
    stacked = stacked.drop_vars(
        [c for c in stacked.coords if "_w" in stacked[c].dims], errors="ignore"
    )

    def best(x: np.ndarray) -> tuple[np.ndarray, ...]:
        shape = x.shape[:-1]
        flat = np.asarray(x, dtype=np.float64).reshape(-1, x.shape[-1])
        # A pixel with a value missing (NaN, inf) matches nothing: its sample is -1
        # and its RMS and parameters NaN, not the table's nearest by chance.
        bad = ~np.isfinite(flat).all(axis=1)
        if bad.any():
            flat = np.where(bad[:, None], 0.0, flat)
        idx = np.empty((len(flat), k), dtype=np.int64)
        rms = np.empty((len(flat), k))
        for a in range(0, len(flat), _BLOCK):
            b = flat[a : a + _BLOCK]
            d2 = (np.einsum("ij,ij->i", b, b)[:, None] - 2.0 * b @ ref.T) + ref_sq
            d2 = np.maximum(d2, 0.0) / ref.shape[1]
            part = (
                np.argpartition(d2, k - 1, axis=1)[:, :k]
                if k < n
                else np.tile(np.arange(n), (len(b), 1))
            )
            rows = np.arange(len(b))[:, None]
            order = np.lexsort((part, d2[rows, part]), axis=1)
            sel = part[rows, order]
            idx[a : a + len(b)] = sel
            rms[a : a + len(b)] = np.sqrt(d2[rows, sel])
        v = values[idx]  # (P, k, nkeys)
        med = np.median(v, axis=1)
        lo, hi = np.percentile(v, [16.0, 84.0], axis=1)
        spread = (hi - lo) / 2.0
        if bad.any():
            idx[bad] = -1
            rms[bad] = np.nan
            med[bad] = np.nan
            spread[bad] = np.nan
        nk = values.shape[1]
        return (
            idx.reshape(*shape, k),
            rms.reshape(*shape, k),
            med.reshape(*shape, nk),
            spread.reshape(*shape, nk),
        )

    idx, rms, med, spread = xr.apply_ufunc(
        best,
        stacked,
        input_core_dims=[["_w"]],
        output_core_dims=[["rank"], ["rank"], ["_key"], ["_key"]],
        dask="parallelized",
        output_dtypes=[np.int64, np.float64, np.float64, np.float64],
        dask_gufunc_kwargs={
            "output_sizes": {"rank": k, "_key": len(keys)},
            "allow_rechunk": True,
        },
    )
    out = xr.Dataset({"sample": idx, "rms": rms})
    for j, key in enumerate(keys):
        out[key] = med.isel(_key=j)
        out[f"{key}_spread"] = spread.isel(_key=j)
    out = out.assign_coords(rank=np.arange(k))
    out.attrs.update(
        {
            "k": k,
            "side": side,
            "quantities": ",".join(names),
            "wavelengths_compared": len(wl),
        }
    )
    return out
