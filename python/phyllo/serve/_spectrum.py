"""``POST /api/spectrum``: the exact solver's spectrum of a leaf, answered as the
text ``phyllo spectrum --format json|csv`` prints for the same request.

Request keys (JSON object): the leaf as ``"preset"`` or ``"leaf"`` (see
:mod:`phyllo.serve._leaf`), and the options of ``phyllo spectrum`` under their
command-line names: ``"side"``, ``"wavelengths"`` (``"400:700:5"``, ``"450,550"``, a
number or a list), ``"source"``, ``"incidence"`` (degrees), ``"estimator"`` (only
``"exact"``: the Monte Carlo estimators' runs are unbounded in time, and the
explorer's Monte Carlo is the goniophotometer's job), ``"grid"`` and ``"format"``
(``"json"``, default, or ``"csv"``). Omitted keys take the command line's
defaults.

A solver worker keeps the geometries it prepared last (:func:`phyllo.prepare`, in
:data:`GEOMETRIES`, a cache of the kind :func:`phyllo.invert` keeps): a request whose
leaf differs from one of them only in its absorbers and thicknesses (a pigment or water slider moved) is solved on that
geometry, which gives the same numbers as solving afresh (the same solver on the same
geometry; the tests compare the texts) in a quarter of the time for ABM-B.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any

import phyllo
from phyllo import _phyllo
from phyllo._errors import bad_input
from phyllo._geometry_cache import GeometryCache
from phyllo.serve._leaf import echo, leaf_from_request

#: The request keys.
KEYS = (
    "leaf",
    "preset",
    "side",
    "wavelengths",
    "source",
    "incidence",
    "estimator",
    "grid",
    "format",
)
#: Most wavelengths in one request: 400-2500 nm every 1 nm. The exact solver takes
#: up to about 2 ms per wavelength and side (ABM-U), so this bounds a request to a
#: few seconds; the core alone allows 100,000.
MAX_WAVELENGTHS = 2101

#: The prepared geometries a solver worker keeps, the last two used (about 65 MB each
#: for ABM-B and ABM-U at their 421 default wavelengths, well inside the workers'
#: bound).
GEOMETRIES = GeometryCache(2)

_RANGE = re.compile(r"^\s*([^:,]+):([^:,]+):([^:,]+)\s*$")


def check_keys(body: Mapping[str, Any], keys: tuple[str, ...]) -> None:
    """Refuse a request key that is not one of ``keys``."""
    for k in body:
        if k not in keys:
            raise bad_input(
                f"invalid request key: {echo(k)} (allowed: {', '.join(keys)})"
            )


def wavelength_count(w: Any) -> int | None:
    """How many wavelengths ``w`` asks for, where that can be told before the core
    reads it (``None`` otherwise: the core then names what is wrong)."""
    if isinstance(w, (int, float)) and not isinstance(w, bool):
        return 1
    if isinstance(w, list):
        return len(w)
    if not isinstance(w, str):
        return None
    m = _RANGE.match(w)
    if m is None:
        return w.count(",") + 1
    try:
        a, b, s = (float(x) for x in m.groups())
    except ValueError:
        return None
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(s)) or s <= 0:
        return None
    return max(0, math.floor((b - a) / s + 1e-9) + 1)


def check_wavelengths(w: Any, field: str = "wavelengths") -> None:
    n = wavelength_count(w)
    if n is not None and n > MAX_WAVELENGTHS:
        raise bad_input(
            f"invalid {field}: {echo(w)} (allowed: at most {MAX_WAVELENGTHS} "
            f"wavelengths a request in phyllo serve; {n} asked)"
        )


def measure(body: Mapping[str, Any]) -> phyllo.Spectrum:
    """The spectrum a request asks for (``ValueError`` for any bad value)."""
    check_keys(body, KEYS)
    estimator = body.get("estimator", "exact")
    if estimator != "exact":
        raise bad_input(
            f"invalid estimator: {echo(estimator)} (allowed: exact; Monte Carlo "
            "runs are the goniophotometer's, POST /api/gonio)"
        )
    leaf = leaf_from_request(body)
    w = body.get("wavelengths")
    check_wavelengths(w)
    settings = {
        "side": body.get("side"),
        "incidence_deg": body.get("incidence"),
        "source": body.get("source"),
        "grid": body.get("grid"),
    }
    try:
        prepared = GEOMETRIES.get(leaf, settings, w)
    except ValueError:
        # The command line's own message for what is wrong.
        phyllo.spectrum(leaf, estimator="exact", wavelengths_nm=w, **settings)
        raise
    return prepared.spectrum(leaf)


def spectrum_text(body: Mapping[str, Any]) -> tuple[str, str]:
    """``(text, media type)``: what ``phyllo spectrum --estimator exact --format
    json|csv`` prints for the request."""
    fmt = body.get("format", "json")
    if fmt not in ("json", "csv"):
        raise bad_input(f"invalid format: {echo(fmt)} (allowed: json or csv)")
    spec = measure(body)
    text = _phyllo.format_result("spectrum", spec.to_json(), fmt)
    return text, ("application/json" if fmt == "json" else "text/csv; charset=utf-8")
