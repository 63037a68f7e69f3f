"""``POST /api/invert``: a leaf fitted to a measured spectrum (:func:`phyllo.invert`),
answered as the JSON ``phyllo invert --format json`` prints for the same fit, with
each free parameter's meaning, unit, bounds and standard deviation beside it.

Request keys (JSON object):

- the measured spectrum, exactly one of ``"measured"`` (a shipped spectrum's id, as
  ``GET /api/measured`` lists them), ``"spectrum"`` (``{"wavelength_nm": [...],
  "reflectance": [...], "transmittance": [...]}``, R and/or T, optionally
  ``"weight"``) and ``"csv"`` (the text of a measured CSV file, as ``phyllo invert
  --measured`` reads one, with its ``"filename"`` for messages; with a ``side``
  column, as ``phyllo spectrum`` writes, one leaf's two faces): parsed in memory,
  never written to disk; with ``"csv"``, ``"columns"`` (the file's own column
  names, ``{"wavelength_nm": "Lambda", "R": "Refl"}``) and ``"percent"`` (``true``:
  R and T in percent) as :func:`phyllo.measured.parse_measured` takes them;
- the start leaf as ``"preset"`` or ``"leaf"`` (as ``POST /api/spectrum``): it holds
  every parameter that is not free;
- ``"free"``: keys of the model's fit parameters (:func:`fit_parameters`, per-area
  contents for ABM-B/U, not the leaf file's concentrations), default
  ``phyllo.invert``'s (:data:`phyllo.invert.DEFAULT_FREE`);
- ``"wavelengths"``: the fit's wavelengths, each a measured one (``"400:2500:10"``,
  ``"450,550"``, a number or a list);
- ``"side"``: the faces to fit, ``adaxial``, ``abaxial`` or ``both`` (default every
  face the spectrum has; for a spectrum of one face without a side of its own, the
  side facing the light, default ``adaxial``); ``"source"`` and ``"incidence"``
  (degrees), as ``POST /api/spectrum``. Both faces are fitted as one leaf, and
  ``rms_sides`` and ``results`` have one entry per face.

Bounds, so that one fit cannot hold the server for minutes (``phyllo invert`` has
none of them): at most :data:`MAX_FIT_WAVELENGTHS` wavelengths (by default the
measured ones inside the model's own grid, 400-700 nm for abm97 and 400-2500 nm for
ABM-B/U, every k-th so that at most that many remain: LOPEX93 every 10 nm), at most
:data:`MAX_FREE` free parameters, one least-squares start, :data:`FIT_SECONDS` in a
solver worker (killed past it), and :data:`MAX_FITS` fits at once.

The answer adds to the command line's JSON (``leaf``, ``free``, ``values``,
``uncertainty``, ``correlation``, ``derived``, ``rms``, ``rms_bands``, ``results``:
the measured and fitted spectrum at the fit's wavelengths, ``sigma``, ``status``,
``message``, ``evaluations``, ``seconds``) ``model``, ``parameters`` (each free key:
``meaning``, ``unit``, ``bounds``, ``value``, ``uncertainty``, ``at_bound``) and
``converged`` (the optimiser stopped on a tolerance, not on its step limit). An
uncertainty is ``null`` where the spectrum does not depend on the parameter.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

import phyllo
from phyllo import _phyllo
from phyllo._errors import bad_input
from phyllo._measured_table import api_message
from phyllo.invert import DEFAULT_FREE, Parameter, parameters
from phyllo.invert._params import check_free
from phyllo.measured import (
    SIDES,
    MeasuredFaces,
    check_faces,
    measured_faces,
    measured_spectrum,
    parse_measured_faces,
)
from phyllo.serve._leaf import display_name, echo, leaf_from_request
from phyllo.serve._measured import measured
from phyllo.serve._spectrum import check_keys, wavelength_count

#: The request keys.
KEYS = (
    "measured",
    "spectrum",
    "csv",
    "filename",
    "columns",
    "percent",
    "leaf",
    "preset",
    "free",
    "wavelengths",
    "side",
    "source",
    "incidence",
)
#: Most wavelengths in one fit: 400-2500 nm every 10 nm. A fit solves 50-120
#: spectra; ABM-U (no depth table) takes about 13 s at this many, ABM-B and abm97
#: under half a second.
MAX_FIT_WAVELENGTHS = 211
#: Most free parameters in one fit: the default four and two lobe exponents (each
#: lobe exponent prepares the geometry again at every change, ~0.1 s).
MAX_FREE = 6
#: Longest a fit may run in its worker, s (ABM-U with three free lobe exponents:
#: about 45 s here).
FIT_SECONDS = 60.0
#: Fits at once: the cores but one, so that the solver's other workers (one more
#: than the cores) keep redrawing the page's spectra while fits run.
MAX_FITS = max(1, (os.cpu_count() or 2) - 1)

_SPECTRUM_KEYS = ("wavelength_nm", "reflectance", "transmittance", "weight")
_RANGE = re.compile(r"^\s*([^:,]+):([^:,]+):([^:,]+)\s*$")


def unavailable() -> str | None:
    """Why this installation cannot fit (scipy missing), or ``None``."""
    if importlib.util.find_spec("scipy") is None:
        return (
            "invert: phyllo.invert needs scipy, which this installation lacks "
            "(pip install 'phyllo[invert]')"
        )
    return None


def _parameter(p: Parameter) -> dict[str, Any]:
    return {
        "key": p.key,
        "meaning": p.meaning,
        "unit": p.unit,
        "bounds": list(p.bounds),
        "geometry": p.geometry,
    }


def fit_parameters() -> dict[str, Any]:
    """What the page's fit panel starts from: per model its fit parameters
    (``phyllo.invert.parameters``: ``key``, ``meaning``, ``unit``, ``bounds``,
    ``geometry``) and ``default_free``; the bounds (``limits``); ``unavailable``
    (why this installation cannot fit, or ``None``)."""
    return {
        "models": {
            m: {
                "parameters": [_parameter(p) for p in parameters(m)],
                "default_free": list(DEFAULT_FREE[m]),
            }
            for m in _phyllo.MODELS
        },
        "limits": {
            "wavelengths": MAX_FIT_WAVELENGTHS,
            "free": MAX_FREE,
            "seconds": FIT_SECONDS,
            "fits": MAX_FITS,
            "starts": 1,
        },
        "unavailable": unavailable(),
    }


def _measured(body: Mapping[str, Any], side: Any) -> MeasuredFaces:
    """The request's measured faces that ``side`` picks (:func:`check_faces`)."""
    if not (side is None or isinstance(side, str)):
        raise TypeError(f"invalid side: {echo(side)} (allowed: adaxial, abaxial, both)")
    check_faces(side)
    lit = side if side in SIDES else "adaxial"
    given = [k for k in ("measured", "spectrum", "csv") if k in body]
    if len(given) != 1:
        raise bad_input(
            'invalid request: give the measured spectrum as exactly one of "measured" '
            '(a shipped spectrum\'s id), "spectrum" (an object of arrays wavelength_nm, '
            'reflectance and/or transmittance) and "csv" (a measured CSV file\'s text)'
        )
    for key in ("filename", "columns", "percent"):
        if key in body and given != ["csv"]:
            raise bad_input(
                f'invalid {key}: {echo(body[key])} (allowed: only with "csv")'
            )
    if given == ["measured"]:
        sid = body["measured"]
        if not isinstance(sid, str):
            raise TypeError(
                f"invalid measured: {echo(sid)} (allowed: a shipped spectrum's id, "
                "GET /api/measured)"
            )
        m = measured(sid)
        one = measured_spectrum(
            m["wavelength_nm"],
            m["reflectance"],
            m["transmittance"],
            side=lit,
            name=m["name"],
            provenance=m["provenance"],
        )
        return measured_faces(one).only(side)
    if given == ["csv"]:
        text = body["csv"]
        if not isinstance(text, str):
            raise TypeError(
                f"invalid csv: {echo(text)} (allowed: the text of a measured CSV file)"
            )
        name = display_name(body.get("filename"))
        percent = body.get("percent", False)
        if not isinstance(percent, bool):
            raise TypeError(
                f"invalid percent: {echo(percent)} (allowed: true or false)"
            )
        try:
            faces = parse_measured_faces(
                text, name, lit, columns=body.get("columns"), percent=percent
            )
        except ValueError as e:
            raise bad_input(api_message(str(e))) from None
        return faces.only(side)
    spec = body["spectrum"]
    allowed = ", ".join(_SPECTRUM_KEYS)
    if not isinstance(spec, Mapping):
        raise TypeError(
            f"invalid spectrum: {echo(spec)} (allowed: an object of arrays {allowed})"
        )
    for k in spec:
        if k not in _SPECTRUM_KEYS:
            raise bad_input(
                f"invalid spectrum: unknown key {echo(k)} (allowed: {allowed})"
            )
    if "wavelength_nm" not in spec:
        raise bad_input(
            "invalid spectrum: no wavelength_nm (allowed: an object of arrays "
            "wavelength_nm and reflectance and/or transmittance)"
        )
    one = measured_spectrum(
        spec["wavelength_nm"],
        spec.get("reflectance"),
        spec.get("transmittance"),
        weight=spec.get("weight"),
        side=lit,
        name="spectrum",
    )
    return measured_faces(one).only(side)


def _listed(value: Any) -> np.ndarray:
    """``"START:END:STEP"`` (end included), ``"450,550"``, a number or a list, as
    wavelengths (nm); its count checked before it is built."""
    bad = bad_input(
        f"invalid wavelengths: {echo(value)} (allowed: START:END:STEP in nm, end "
        "included, a list 450,550, a number or a list of numbers)"
    )
    n = wavelength_count(value)
    if n is not None and n > MAX_FIT_WAVELENGTHS:
        raise bad_input(
            f"invalid wavelengths: {echo(value)} (allowed: at most "
            f"{MAX_FIT_WAVELENGTHS} wavelengths a fit in phyllo serve; {n} asked)"
        )
    if isinstance(value, bool):
        raise bad
    if isinstance(value, (int, float)):
        return np.array([float(value)])
    if isinstance(value, list):
        if not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in value
        ):
            raise bad
        return np.array(value, dtype=np.float64)
    if not isinstance(value, str):
        raise bad
    try:
        m = _RANGE.match(value)
        if m is None:
            return np.array([float(x) for x in value.split(",")])
        a, b, s = (float(x) for x in m.groups())
    except ValueError:
        raise bad from None
    if (
        not (math.isfinite(a) and math.isfinite(b) and math.isfinite(s))
        or s <= 0
        or b < a
    ):
        raise bad
    return a + s * np.arange(math.floor((b - a) / s + 1e-9) + 1)


def fit_wavelengths(m: MeasuredFaces, leaf: phyllo.Leaf, value: Any) -> np.ndarray:
    """The fit's wavelengths: ``value`` (each must be measured: the core checks), or
    by default the measured ones inside the span of the model's own grid, every
    k-th so that at most :data:`MAX_FIT_WAVELENGTHS` remain."""
    if value is not None:
        return _listed(value)
    grid = leaf.default_wavelengths_nm()
    lo, hi = float(np.min(grid)), float(np.max(grid))
    w = m.wavelength_nm[(m.wavelength_nm >= lo) & (m.wavelength_nm <= hi)]
    if len(w) == 0:
        raise bad_input(
            f"invalid wavelengths: none of the measured {m.wavelength_nm[0]:g}-"
            f"{m.wavelength_nm[-1]:g} nm lies in {lo:g}-{hi:g} nm, the {leaf.model} "
            'model\'s grid (allowed: name them in "wavelengths")'
        )
    step = math.ceil(len(w) / MAX_FIT_WAVELENGTHS)
    return w[::step]


def _free(leaf: phyllo.Leaf, free: Any) -> tuple[str, ...]:
    if free is not None and not (
        isinstance(free, str)
        or (isinstance(free, list) and all(isinstance(k, str) for k in free))
    ):
        raise TypeError(
            f"invalid free: {echo(free)} (allowed: a list of the fit's parameter keys)"
        )
    keys = check_free(leaf.model, free, {})
    if len(keys) > MAX_FREE:
        raise bad_input(
            f"invalid free: {len(keys)} parameters (allowed: at most {MAX_FREE} a fit "
            "in phyllo serve; phyllo invert has no such bound)"
        )
    return keys


def _incidence(value: Any) -> float:
    if value is None:
        return 8.0
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(
            f"invalid incidence: {echo(value)} (allowed: degrees, a number)"
        )
    return float(value)


def _at_bound(p: Parameter, v: float) -> bool:
    lo, hi = p.bounds
    tol = 1e-6 * max(p.scale, abs(v))
    return abs(v - lo) <= tol or abs(v - hi) <= tol


def invert_request(body: Mapping[str, Any]) -> dict[str, Any]:
    """The fit a request asks for, as the answer's JSON object (``ValueError`` or
    ``TypeError`` with the core's message for any bad value)."""
    check_keys(body, KEYS)
    why = unavailable()
    if why is not None:
        raise RuntimeError(why)
    leaf = leaf_from_request(body)
    keys = _free(leaf, body.get("free"))
    m = _measured(body, body.get("side"))
    w = fit_wavelengths(m, leaf, body.get("wavelengths"))
    incidence = _incidence(body.get("incidence"))
    fit = phyllo.invert(
        m,
        start=leaf,
        free=list(keys),
        wavelengths_nm=w,
        source=body.get("source"),
        incidence_deg=incidence,
        starts=1,
    )
    out = fit.to_json()
    table = {p.key: p for p in parameters(leaf.model)}
    out["model"] = leaf.model
    out["parameters"] = [
        {
            **_parameter(table[k]),
            "value": out["values"][k],
            "uncertainty": out["uncertainty"][k],
            "at_bound": _at_bound(table[k], fit.values[k]),
        }
        for k in fit.free
    ]
    out["converged"] = fit.status > 0
    return out


def invert_text(body: Mapping[str, Any]) -> tuple[str, str]:
    """``(JSON text, media type)`` of :func:`invert_request` (a solver task)."""
    return json.dumps(invert_request(body), allow_nan=False), "application/json"
