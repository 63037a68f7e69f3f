"""Inversion: a leaf's biochemistry and structure from its measured reflectance
and/or transmittance.

:func:`invert` fits the free parameters of an ``abm97``, ``abmb`` or ``abmu`` leaf
to a measured spectrum with the exact solver as the forward model (noise-free,
milliseconds a spectrum: :func:`phyllo.prepare`), and returns an :class:`Inversion`:
the fitted leaf (a complete leaf file), one standard deviation per free parameter
and their correlations, the per-area contents in PROSPECT's units, the fitted
spectrum beside the measured one with its RMS per band, the spectra solved and the
seconds.

Free parameters (``phyllo.invert.parameters(model)``; units in the names):

=========================  ==========================================  ===============
key                        meaning                                     default bounds
=========================  ==========================================  ===============
``chlorophyll_ab_ug_cm2``  chlorophyll a+b, ug/cm^2 (abmb, abmu)       0-200
``carotenoids_ug_cm2``     carotenoids, ug/cm^2                        0-50
``water_cm``               equivalent water thickness = t_m, cm        0.001-0.1
``dry_matter_g_cm2``       protein + cellulose + lignin, g/cm^2        0-0.05
``protein_g_cm2``, ...     each part of the dry matter alone, g/cm^2   0-0.05
lobe exponents             ``cuticle_undulations``, ...: geometry      0-1000
``chlorophyll_ug_cm2``     chlorophyll a+b, ug/cm^2 (abm97)            0-200
``eta_c``, ``ob``, ...     abm97's indices and oblateness: geometry    1-3, 0-1000
=========================  ==========================================  ===============

Defaults: for ``abmb``/``abmu`` chlorophyll a+b, carotenoids, water and dry matter
(``DEFAULT_FREE``); for ``abm97`` its chlorophyll and carotenoids. These assume the
start leaf's structure (its lobe exponents): where a leaf's structure differs, they
are biased (synthetic ABM-B leaves with other lobes: chlorophyll and water up to 40%
low), and ``free="structure"`` (``STRUCTURE_FREE``: the defaults and the lobe
exponents) recovers them within 0.5%, at 15-65 s a fit instead of half a second. The start leaf
(default the model's preset: ``soybean-0219``, ``corn-0141``, ``soybean-1997``) holds
everything not free; ``fixed`` sets fit parameters or the leaf file's own keys on it.
How a fit is made (coarse look-up table, bounded least squares, the covariance):
:mod:`phyllo.invert._fit`; how contents make a leaf: :mod:`phyllo.invert._params`.

>>> import phyllo
>>> from phyllo.measured import lopex
>>> m = lopex("soybean").select(range(400, 2501, 50))
>>> fit = phyllo.invert(m, model="abmb")
>>> sorted(fit.derived)
['carotenoids_ug_cm2', 'chlorophyll_ab_ug_cm2', 'dry_matter_g_cm2', 'water_cm']

Measured input: a :class:`~phyllo.measured.MeasuredSpectrum`, a CSV path
(``wavelength_nm`` and ``reflectance`` and/or ``transmittance`` columns, optionally
``weight``; with a ``side`` column, ``adaxial``/``abaxial`` per row as ``phyllo
spectrum`` writes it, every face in the file; names in any case and common
aliases such as ``wavelength``, ``wl``, ``R``, ``T``, comma, semicolon, tab or
whitespace-separated, other names mapped with ``columns=``, percent read with
``percent=True``: :func:`~phyllo.measured.parse_measured`), ``"lopex:ID"`` for a
shipped LOPEX93 spectrum, a mapping of arrays (``{"wavelength_nm": ...,
"reflectance": ...}``), a tuple ``(wavelength_nm, reflectance[, transmittance])``,
a mapping of faces
(``{"adaxial": ..., "abaxial": ...}``, each any of the above), or a list of them
(fitted in parallel; a list of results). Both faces of one leaf are fitted together
as one leaf (``side="both"``, the default where both are measured): the result's
``rms_sides`` gives each face's RMS. Bad input raises one-line ``ValueError`` naming the
field, the value and what is allowed. From the shell: ``phyllo invert``
(``python -m phyllo.invert --help``).
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from phyllo import _phyllo
from phyllo._errors import bad_input
from phyllo.invert._fit import Problem, run
from phyllo.invert._params import (
    DEFAULT_FREE,
    DEFAULT_START,
    DERIVED_KEYS,
    MODELS,
    STRUCTURE_FREE,
    LeafMaker,
    Parameter,
    apply_fixed,
    check_free,
    contents,
    derived,
    parameters,
)
from phyllo.invert._result import BANDS, Inversion, leaf_toml, summary_csv
from phyllo.measured import (
    SIDES,
    MeasuredFaces,
    MeasuredSpectrum,
    check_faces,
    column_mapping,
    lopex,
    measured_faces,
    measured_spectrum,
    read_measured_faces,
)

__all__ = [
    "BANDS",
    "DEFAULT_FREE",
    "DEFAULT_START",
    "DERIVED_KEYS",
    "MODELS",
    "STRUCTURE_FREE",
    "Inversion",
    "Parameter",
    "as_measured",
    "invert",
    "leaf_toml",
    "parameters",
    "summary_csv",
]


def _one_face(
    measured: Any,
    face: str | None = None,
    columns: dict[str, str] | None = None,
    percent: bool = False,
) -> MeasuredFaces:
    """The faces of one measured input that is not a mapping of faces (``columns``
    and ``percent``: how a CSV file is read)."""
    if isinstance(measured, MeasuredFaces):
        return measured
    if isinstance(measured, MeasuredSpectrum):
        m = measured
    elif isinstance(measured, str) and measured.startswith("lopex:"):
        m = lopex(measured[len("lopex:") :])
    elif isinstance(measured, (str, os.PathLike)):
        return read_measured_faces(
            measured, side=face or "adaxial", columns=columns, percent=percent
        )
    elif isinstance(measured, tuple) and _is_arrays(measured):
        # (wavelength_nm, reflectance) or (wavelength_nm, reflectance, transmittance)
        m = measured_spectrum(*measured)
    elif isinstance(measured, Mapping):
        allowed = {"wavelength_nm", "reflectance", "transmittance", "weight", "name"}
        unknown = sorted(set(measured) - allowed)
        if unknown:
            raise bad_input(
                f"invalid measured: unknown key {unknown[0]!r} (allowed: "
                f"{', '.join(sorted(allowed))}, or a mapping of faces adaxial, "
                "abaxial)"
            )
        if "wavelength_nm" not in measured:
            raise bad_input(
                "invalid measured: no wavelength_nm (allowed: a mapping "
                "with wavelength_nm and reflectance and/or transmittance)"
            )
        m = measured_spectrum(
            measured["wavelength_nm"],
            measured.get("reflectance"),
            measured.get("transmittance"),
            weight=measured.get("weight"),
            name=str(measured.get("name", "measured")),
        )
    else:
        raise bad_input(
            f"invalid measured: {type(measured).__name__} (allowed: a "
            "MeasuredSpectrum, a CSV path, 'lopex:ID', a mapping of arrays, a "
            "mapping of faces {adaxial: ..., abaxial: ...}, or a list of them)"
        )
    if face is not None and m.side != face:
        m = m.replace(side=face)
    return MeasuredFaces((m,))


def _reads_file(measured: Any) -> bool:
    """Whether a measured input (or a list or mapping of them) names a CSV file."""
    if isinstance(measured, str):
        return not measured.startswith("lopex:")
    if isinstance(measured, os.PathLike):
        return True
    if isinstance(measured, Mapping):
        return set(measured) <= set(SIDES) and any(map(_reads_file, measured.values()))
    if isinstance(measured, list) or (
        isinstance(measured, tuple) and not _is_arrays(measured)
    ):
        return any(map(_reads_file, measured))
    return False


def _is_arrays(measured: tuple[Any, ...]) -> bool:
    """Whether a tuple is ``(wavelength_nm, reflectance[, transmittance])``."""
    return len(measured) in (2, 3) and not any(
        isinstance(x, (str, os.PathLike, Mapping, MeasuredSpectrum, MeasuredFaces))
        for x in measured
    )


def as_measured(
    measured: Any,
    side: str | None = None,
    *,
    columns: Any = None,
    percent: bool = False,
) -> MeasuredFaces:
    """The :class:`~phyllo.measured.MeasuredFaces` of any measured input that
    :func:`invert` takes (one leaf): a spectrum of one face, a CSV file (with a
    ``side`` column, every face in it), or a mapping ``{"adaxial": ...,
    "abaxial": ...}`` of one input per face. ``side`` picks faces (``adaxial``,
    ``abaxial``, ``both``; default every face given); for an input of one face
    without a side of its own (arrays, a CSV without a ``side`` column) it says
    which side faced the light. ``columns`` and ``percent``: how CSV files are read
    (:func:`~phyllo.measured.parse_measured`: a mapping of the file's column names,
    reflectance and transmittance in percent); other inputs are taken as they
    are."""
    check_faces(side)
    columns = column_mapping(columns)
    if isinstance(measured, Mapping) and set(measured) and set(measured) <= set(SIDES):
        faces = []
        for face, item in measured.items():
            got = _one_face(item, face, columns, percent)
            faces.append(
                got.only(face).faces[0] if len(got.faces) > 1 else got.faces[0]
            )
        return measured_faces(faces).only(side)
    return _one_face(measured, side if side in SIDES else None, columns, percent).only(
        side
    )


def _start_leaf(model: str | None, start: Any) -> _phyllo.Leaf:
    if start is None:
        if model is None:
            raise bad_input(
                f"invalid model: none given (allowed: {', '.join(MODELS)}, or a "
                "start leaf)"
            )
        if model not in MODELS:
            raise bad_input(f"invalid model: {model!r} (allowed: {', '.join(MODELS)})")
        return _phyllo.Leaf.preset(DEFAULT_START[model])
    if isinstance(start, str):
        start = _phyllo.Leaf.preset(start)
    if not isinstance(start, _phyllo.Leaf):
        raise bad_input(
            f"invalid start: {type(start).__name__} (allowed: a phyllo.Leaf or a "
            "preset name)"
        )
    if start.model not in MODELS:
        raise bad_input(
            f"invalid start: model {start.model!r} (allowed: {', '.join(MODELS)})"
        )
    if model is not None and model != start.model:
        raise bad_input(
            f"invalid model: {model!r} (the start leaf is {start.model}; allowed: "
            "the start leaf's model)"
        )
    return start


def _bounds(
    free: Sequence[Parameter], x0: np.ndarray, bounds: Mapping[str, Any] | None
) -> tuple[np.ndarray, np.ndarray]:
    keys = [p.key for p in free]
    bounds = dict(bounds or {})
    for k in bounds:
        if k not in keys:
            raise bad_input(
                f"invalid bounds: {k!r} is not free (allowed: bounds of the free keys "
                f"{', '.join(keys)})"
            )
    lo = np.empty(len(free))
    hi = np.empty(len(free))
    for i, p in enumerate(free):
        a, b = p.bounds
        if p.key in bounds:
            try:
                a, b = (float(v) for v in bounds[p.key])
            except (TypeError, ValueError):
                raise bad_input(
                    f"invalid bounds: {p.key}={bounds[p.key]!r} (allowed: a pair "
                    "(low, high) of numbers)"
                ) from None
            if not (np.isfinite(a) and np.isfinite(b) and a < b):
                raise bad_input(
                    f"invalid bounds: {p.key}=({a:g}, {b:g}) (allowed: finite, low < "
                    "high)"
                )
        if not a <= x0[i] <= b:
            raise bad_input(
                f"invalid bounds: {p.key} in [{a:g}, {b:g}] excludes the start's "
                f"{x0[i]:g} (allowed: bounds around the start value, or another "
                "start)"
            )
        lo[i], hi[i] = a, b
    return lo, hi


def _prior(
    free: Sequence[Parameter], prior: Mapping[str, Any] | None
) -> dict[str, tuple[float, float]]:
    keys = [p.key for p in free]
    out = {}
    for k, v in (prior or {}).items():
        if k not in keys:
            raise bad_input(
                f"invalid prior: {k!r} is not free (allowed: priors of the free keys "
                f"{', '.join(keys)})"
            )
        try:
            mean, sd = (float(x) for x in v)
        except (TypeError, ValueError):
            raise bad_input(
                f"invalid prior: {k}={v!r} (allowed: a pair (mean, sd))"
            ) from None
        if not (np.isfinite(mean) and np.isfinite(sd) and sd > 0):
            raise bad_input(
                f"invalid prior: {k}=({mean:g}, {sd:g}) (allowed: finite mean, sd > 0)"
            )
        out[k] = (mean, sd)
    return out


def _fit_wavelengths(
    m: MeasuredFaces, leaf: _phyllo.Leaf, wavelengths_nm: Any, weights: Any
) -> MeasuredFaces:
    if weights is not None:
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != m.wavelength_nm.shape:
            raise bad_input(
                f"invalid weights: {w.size} values (allowed: one per measured "
                f"wavelength, {len(m.wavelength_nm)})"
            )
        m = MeasuredFaces(tuple(f.replace(weight=f.weight * w) for f in m.faces))
    if wavelengths_nm is not None:
        m = m.select(wavelengths_nm)
    lo, hi = leaf.wavelength_range_nm
    outside = (m.wavelength_nm < lo) | (m.wavelength_nm > hi)
    if outside.any():
        raise bad_input(
            f"invalid wavelengths_nm: {m.wavelength_nm[outside][0]:g} (allowed: "
            f"{lo:g}-{hi:g} nm, the {leaf.model} model's range; choose a subset with "
            "wavelengths_nm)"
        )
    if not any((f.weight > 0).any() for f in m.faces):
        raise bad_input("invalid weights: all zero at the fit's wavelengths")
    # Weights are relative: scaled to a mean of 1 over the values fitted, so that a
    # uniform weight of 1e-30 fits as 1 does (and noise_sd is at the mean weight).
    positive = np.concatenate([f.weight[f.weight > 0] for f in m.faces])
    mean = float(np.mean(positive))
    if not (np.isfinite(mean) and mean > 0):
        raise bad_input(
            f"invalid weights: mean {mean:g} (allowed: finite relative weights >= 0)"
        )
    if mean != 1.0:
        m = MeasuredFaces(tuple(f.replace(weight=f.weight / mean) for f in m.faces))
    return m


def _check_determined(
    m: MeasuredFaces, keys: tuple[str, ...], prior: Mapping[str, Any], noise_sd: Any
) -> None:
    """Refuse a fit with fewer measured values (weighted above 0) than free
    parameters, or, with the noise to be estimated from the residuals, no more: its
    optimum is not unique and its uncertainties would mean nothing. A prior on a
    key counts as one value."""
    values = sum(
        int(np.count_nonzero(f.weight > 0))
        * ((f.reflectance is not None) + (f.transmittance is not None))
        for f in m.faces
    ) + sum(1 for k in keys if k in prior)
    need = len(keys) + (1 if noise_sd is None else 0)
    if values < need:
        hint = (
            ", one more than the free parameters, to estimate the noise from; or "
            "give noise_sd"
            if noise_sd is None
            else ""
        )
        raise bad_input(
            f"invalid wavelengths_nm: {len(m.wavelength_nm)} wavelength(s) of "
            f"{m.name} give {values} measured value(s) for {len(keys)} free "
            f"parameters (allowed: at least {need}{hint})"
        )


def _problem(
    m: MeasuredFaces,
    start: _phyllo.Leaf,
    keys: tuple[str, ...],
    bounds: Any,
    prior: Any,
    settings: dict[str, Any],
    noise_sd: float | None,
) -> tuple[Problem, np.ndarray]:
    table = {p.key: p for p in parameters(start.model)}
    free = tuple(table[k] for k in keys)
    c = contents(start)
    x0 = np.array([c[k] for k in keys], dtype=np.float64)
    lo, hi = _bounds(free, x0, bounds)
    problem = Problem(
        measured=m,
        maker=LeafMaker(start),
        free=free,
        bounds=(lo, hi),
        settings=settings,
        prior=_prior(free, prior),
        noise_sd=noise_sd,
    )
    return problem, x0


def invert(
    measured: Any,
    model: str | None = None,
    side: str | None = None,
    free: Sequence[str] | str | None = None,
    fixed: Mapping[str, Any] | None = None,
    start: _phyllo.Leaf | str | None = None,
    prior: Mapping[str, tuple[float, float]] | None = None,
    wavelengths_nm: Any = None,
    weights: Any = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    source: str | None = None,
    incidence_deg: float = 8.0,
    grid: int | None = None,
    starts: int = 1,
    noise_sd: float | None = None,
    seed: int = 0,
    threads: int | None = None,
    table: bool = True,
    columns: Mapping[str, str] | str | None = None,
    percent: bool = False,
) -> Any:
    """Fit a leaf to a measured spectrum (or to each of a list of them, in
    parallel); returns an :class:`Inversion` (a list of them for a list).

    ``measured``: see the module. ``model``: ``abm97``, ``abm97-reduced``, ``abmb``,
    ``abmu`` or ``dorsiventral`` (default the start leaf's). ``side``: which faces
    enter the fit, ``adaxial``, ``abaxial`` or ``both`` (default every face
    measured; for a spectrum of one face without a side of its own, the side that
    faced the light, default adaxial). ``free``: keys to fit (a list or a
    comma-separated string), ``"default"`` (:data:`DEFAULT_FREE`, the default) or
    ``"structure"`` (:data:`STRUCTURE_FREE`). ``fixed``: values set on
    the start leaf (fit keys or the leaf file's keys). ``start``: the start leaf or a
    preset name (default the model's preset). ``prior``: Gaussian priors ``{key:
    (mean, sd)}`` of free keys. ``wavelengths_nm``: fit these of the measured
    wavelengths only (each must be measured and in the model's range). ``weights``:
    relative weights per measured wavelength (times the file's ``weight`` column).
    ``bounds``: ``{key: (low, high)}`` instead of the defaults; they must hold the
    start. ``source``, ``incidence_deg``, ``grid``, ``threads``: the instrument
    and solver, as :func:`phyllo.prepare`. ``starts``: least-squares runs from the
    best candidates of the look-up table (default 1). ``noise_sd``: the
    measurement's standard deviation at the mean weight (weights are relative, scaled
    to a mean of 1), if known (default estimated from
    the residuals). ``seed``: the look-up table's Sobol scrambling. ``table``:
    solve by :func:`phyllo.prepare`'s table in the absorbing layer's optical depth
    where the model has one (``abm97``, ``abmb``: within 3e-8 of the exact values,
    several times faster); ``False`` solves every leaf afresh. ``columns``: the
    measured CSV files' own column names, ``{"wavelength_nm": "Lambda",
    "reflectance": "Refl"}`` (keys also ``wl``, ``R``, ``T``; or ``"wl=Lambda,R=Refl"``)
    where the reader's aliases do not find them; ``percent``: the files' reflectance
    and transmittance are percent, divided by 100 (without it a value above 1.5 is
    refused as percent). Both apply to CSV files only
    (:func:`~phyllo.measured.parse_measured`); given without one, they are refused.
    """
    t0 = time.perf_counter()
    fixed = dict(fixed or {})
    leaf = _start_leaf(model, start)
    leaf = apply_fixed(leaf, fixed)
    keys = check_free(leaf.model, free, fixed)
    if (
        isinstance(starts, bool)
        or not isinstance(starts, (int, np.integer))
        or starts < 1
    ):
        raise bad_input(f"invalid starts: {starts!r} (allowed: an integer >= 1)")
    if noise_sd is not None and not (
        isinstance(noise_sd, (int, float, np.integer, np.floating))
        and not isinstance(noise_sd, bool)
        and np.isfinite(noise_sd)
        and noise_sd > 0
    ):
        raise bad_input(f"invalid noise_sd: {noise_sd!r} (allowed: a number > 0)")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise bad_input(f"invalid seed: {seed!r} (allowed: an integer >= 0)")
    if prior is not None and not isinstance(prior, Mapping):
        raise bad_input(
            f"invalid prior: {prior!r} (allowed: a mapping {{key: (mean, sd)}} of "
            "free keys)"
        )
    # A list (or a tuple of inputs) is many spectra; ``(wavelength_nm, R[, T])`` is
    # one.
    many = isinstance(measured, list) or (
        isinstance(measured, tuple) and not _is_arrays(measured)
    )
    items = list(measured) if many else [measured]
    if not items:
        raise bad_input(
            "invalid measured: an empty list (allowed: one or more spectra)"
        )
    columns = column_mapping(columns)
    if not isinstance(percent, (bool, np.bool_)):
        raise bad_input(f"invalid percent: {percent!r} (allowed: True or False)")
    if (columns or percent) and not _reads_file(items):
        what = "columns" if columns else "percent"
        raise bad_input(
            f"invalid {what}: no measured CSV file to read with it (allowed: with "
            "measured CSV files; other inputs are taken as they are)"
        )
    spectra = [as_measured(x, side, columns=columns, percent=percent) for x in items]
    spectra = [_fit_wavelengths(m, leaf, wavelengths_nm, weights) for m in spectra]
    problems = []
    for m in spectra:
        settings = {
            "side": m.side,  # one face, or "both"
            "incidence_deg": float(incidence_deg),
            "source": source,
            "grid": grid,
            "threads": threads,
            "table": bool(table),
        }
        problems.append(_problem(m, leaf, keys, bounds, prior, settings, noise_sd))
    for m in spectra:
        _check_determined(m, keys, prior or {}, noise_sd)
    if len(problems) > 1:
        # Prepare the shared geometry once before the threads start.
        problems[0][0].solve([problems[0][1]])

    def one(item: tuple[Problem, np.ndarray]) -> Inversion:
        problem, x0 = item
        fit = run(problem, x0, starts=int(starts), seed=int(seed))
        return _inversion(problem, fit)

    if len(problems) == 1:
        # One spectrum: its seconds are the whole call's, preparing included.
        results = [
            dataclasses.replace(one(problems[0]), seconds=time.perf_counter() - t0)
        ]
    else:
        workers = threads or os.cpu_count() or 1
        with ThreadPoolExecutor(max_workers=min(workers, len(problems))) as pool:
            results = list(pool.map(one, problems))
    return results if many else results[0]


def _inversion(problem: Problem, fit: Mapping[str, Any]) -> Inversion:
    x = fit["x"]
    r, t = problem.solve([x])
    r, t = r[0], t[0]
    leaf = problem.leaves([x])[0]
    cov = fit["covariance"]
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    corr[~np.isfinite(corr)] = np.nan
    keys = tuple(p.key for p in problem.free)
    return Inversion(
        leaf=leaf,
        free=keys,
        values={k: float(v) for k, v in zip(keys, x)},
        uncertainty={k: float(v) for k, v in zip(keys, sd)},
        correlation=corr,
        derived=derived(leaf),
        faces=problem.measured,
        face_reflectance={f.side: r[k] for k, f in enumerate(problem.measured.faces)},
        face_transmittance={f.side: t[k] for k, f in enumerate(problem.measured.faces)},
        evaluations=problem.evaluations,
        seconds=fit["seconds"],
        sigma=fit["sigma"],
        status=fit["status"],
        message=fit["message"],
    )
