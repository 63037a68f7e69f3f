"""4SAIL: the canopy reflectance factors of a leaf (``prosail.run_sail``)."""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from phyllo._errors import bad_input
from phyllo.canopy._inputs import (
    ALL_ORDER,
    FACTORS,
    canopy_parameters,
    check_factors,
    check_leaf_values,
    leaf_on_grid,
    prosail_module,
    soil_spectrum,
)
from phyllo.canopy._result import CanopySpectrum


def sail(
    leaf: Any = None,
    *,
    lai: float,
    lidfa: float = 57.0,
    lidfb: float = 0.0,
    typelidf: int = 2,
    hspot: float = 0.01,
    tts: float = 30.0,
    tto: float = 0.0,
    psi: float = 0.0,
    soil: str | os.PathLike[str] | Any = "dry",
    factor: str | Sequence[str] = "SDR",
    leaf_sides: str | None = None,
    estimator: str | None = "exact",
    leaf_spectrum: Any = None,
    label: str | None = None,
    **spectrum_options: Any,
) -> CanopySpectrum:
    """Canopy reflectance of a leaf through 4SAIL (``prosail.run_sail``).

    Parameters
    ----------
    leaf
        A :class:`phyllo.Leaf` (measured by :func:`phyllo.spectrum` on the 1-nm
        grid within 400-2500 nm and its model's span) or a :class:`phyllo.Spectrum`
        already measured (interpolated linearly onto the 1-nm grid it covers).
    lai, lidfa, lidfb, typelidf, hspot, tts, tto, psi, soil, factor
        The canopy (see the module's table; angles in degrees).
    leaf_sides
        ``"adaxial"`` (default), ``"abaxial"`` or ``"mean"``: which measurement of
        the leaf 4SAIL gets for both faces (see the module's notes).
    estimator
        :func:`phyllo.spectrum`'s estimator (default ``"exact"``: no rays).
    leaf_spectrum
        Instead of ``leaf``: ``(wavelength_nm, reflectance, transmittance)`` to hand
        to 4SAIL (e.g. PROSPECT's, ``prosail.run_prospect``).
    label
        The leaf's name for the plot (default the model's).
    spectrum_options
        Passed to :func:`phyllo.spectrum` (``rays``, ``seed``, ``grid``, ...).

    Returns
    -------
    CanopySpectrum

    Raises
    ------
    ValueError
        One line for a bad parameter, a leaf or soil spectrum that is not one, or a
        lossless leaf.
    """
    start = time.perf_counter()
    params = canopy_parameters(
        lai=lai,
        lidfa=lidfa,
        lidfb=lidfb,
        typelidf=typelidf,
        hspot=hspot,
        tts=tts,
        tto=tto,
        psi=psi,
    )
    factors = check_factors(factor)
    grid, r, t, leaf_dict, instrument = leaf_on_grid(
        leaf, leaf_spectrum, leaf_sides, estimator, spectrum_options
    )
    check_leaf_values("leaf spectrum", grid, r, t)
    soil_r, soil_info = soil_spectrum(soil, grid)
    prosail = prosail_module()
    result = prosail.run_sail(
        r,
        t,
        params["lai"],
        params["lidfa"],
        params["hspot"],
        params["tts"],
        params["tto"],
        params["psi"],
        typelidf=params["typelidf"],
        lidfb=params["lidfb"],
        factor="ALL",
        rsoil0=soil_r,
    )
    by_name = dict(zip(ALL_ORDER, result))
    out = {}
    for name in factors:
        v = np.broadcast_to(np.asarray(by_name[name], dtype=np.float64), grid.shape)
        if not np.all(np.isfinite(v)):
            bad = grid[~np.isfinite(v)][0]
            raise bad_input(
                f"invalid canopy: 4SAIL gave a non-finite {name} at {bad:g} nm for "
                "these parameters"
            )
        out[name] = v.copy()
    parameters = {
        "model": "4SAIL (prosail.run_sail)",
        "prosail_version": getattr(prosail, "__version__", "?"),
        "lai": params["lai"],
        "typelidf": params["typelidf"],
        "lidfa": params["lidfa"],
        "lidfb": params["lidfb"],
        "hspot": params["hspot"],
        "sun_zenith_deg": params["tts"],
        "view_zenith_deg": params["tto"],
        "relative_azimuth_deg": params["psi"],
        **soil_info,
        "factors": {k: FACTORS[k] for k in factors},
        "leaf_sides": None if leaf_spectrum is not None else (leaf_sides or "adaxial"),
    }
    if label is None:
        label = str(leaf_dict.get("model", "given"))
    return CanopySpectrum(
        grid,
        out,
        r,
        t,
        soil_r,
        leaf_dict,
        instrument,
        parameters,
        label=label,
        seconds=time.perf_counter() - start,
    )
