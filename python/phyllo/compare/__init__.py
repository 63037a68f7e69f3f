"""Measured leaves of both faces against phyllo's models and PROSPECT-D, side by side.

:func:`compare` fits every leaf of a folder (CSV files with a ``side`` column: the
adaxial and the abaxial face of one leaf, as :func:`phyllo.measured.read_measured_faces`
reads them) three ways with each phyllo model, and with PROSPECT-D (Feret et al.
2017, ``prosail.run_prospect``, version D) as the field's reference:

- **per face**: each face fitted on its own (PROSPECT-D: free ``N``, ``Cab``, ``Car``,
  ``Ant``, ``Cw``, ``Cm``, ``scipy.optimize.least_squares`` from 3 starts; phyllo:
  :func:`phyllo.invert` of that face);
- **both faces**: one phyllo leaf fitted to both faces at once (``side="both"``);
  PROSPECT-D has one spectrum for both faces, so its row is its per-face fit;
- **the other face predicted**: the leaf fitted to the adaxial face, solved with the
  abaxial face toward the light, against the measured abaxial face (and the other way
  round). PROSPECT-D predicts the same spectrum for both faces.

A leaf measured on one face (LOPEX93's adaxial faces, a CSV without a ``side``
column) gets the per-face fits of that face only; its other columns are ``-`` (JSON
``null``) where no leaf of the folder had them.

Each is reported as the RMS of model minus measured reflectance and transmittance over
the measured wavelengths, per face, with the seconds each fit took; the summary gives
the median over leaves. From the shell: ``phyllo compare --measured DIR`` (``python -m
phyllo.compare --help``).

The measured leaves of ``shared/data/jalter/`` are JaLTER ERDP-2013-02: Noda, H. M.,
Motohka, T., Murakami, K., Muraoka, H., Nasahara, K. N. (2013), "Reflectance and
transmittance spectra of leaves and shoots of 22 vascular plant species and reflectance
spectra of trunks and branches of 12 tree species in Japan", Ecological Research data
paper ERDP-2013-02; cite it beside any figure made from them.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from phyllo._errors import bad_input
from phyllo.measured import (
    SIDES,
    MeasuredFaces,
    MeasuredSpectrum,
    column_mapping,
    read_measured_faces,
)

__all__ = ["LeafComparison", "compare", "compare_leaf", "prospect_fit", "summary"]

#: The models :func:`compare` fits by default (phyllo's, then PROSPECT-D).
DEFAULT_MODELS = ("abmb", "dorsiventral")

#: The name of the PROSPECT-D rows.
PROSPECT = "prospect-d"

#: PROSPECT-D's free parameters: (name, start, low, high).
_PROSPECT_PARAMETERS = (
    ("N", 1.5, 1.0, 4.0),
    ("Cab", 40.0, 0.0, 150.0),
    ("Car", 8.0, 0.0, 40.0),
    ("Ant", 1.0, 0.0, 40.0),
    ("Cw", 0.01, 1e-4, 0.08),
    ("Cm", 0.005, 1e-4, 0.05),
)

#: PROSPECT-D's extra starts (besides the first): leaves thinner, thicker, greener.
_PROSPECT_STARTS = (
    (1.2, 20.0, 5.0, 0.5, 0.005, 0.003),
    (2.2, 60.0, 12.0, 3.0, 0.02, 0.008),
)


def _rms(a: np.ndarray, b: np.ndarray | None) -> float:
    if b is None:
        return float("nan")
    d = a - b
    return float(np.sqrt(np.mean(d * d)))


def _prospect(x: Sequence[float], w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import prosail

    n, cab, car, ant, cw, cm = x
    wl, r, t = prosail.run_prospect(
        n, cab, car, 0.0, cw, cm, ant=ant, prospect_version="D"
    )
    idx = np.searchsorted(wl, w)
    return np.asarray(r)[idx], np.asarray(t)[idx]


def prospect_fit(face: MeasuredSpectrum) -> dict[str, Any]:
    """PROSPECT-D fitted to one face: free N, Cab, Car, Ant, Cw, Cm, bounded least
    squares from 3 starts; ``values``, ``reflectance``, ``transmittance`` (at the
    face's wavelengths), ``seconds``."""
    from scipy.optimize import least_squares

    t0 = time.perf_counter()
    w = np.rint(face.wavelength_nm).astype(int)
    lo = np.array([p[2] for p in _PROSPECT_PARAMETERS])
    hi = np.array([p[3] for p in _PROSPECT_PARAMETERS])
    scale = np.array([1.0, 20.0, 5.0, 2.0, 0.01, 0.004])
    sw = np.sqrt(face.weight)

    def res(x: np.ndarray) -> np.ndarray:
        r, t = _prospect(x, w)
        parts = []
        if face.reflectance is not None:
            parts.append((r - face.reflectance) * sw)
        if face.transmittance is not None:
            parts.append((t - face.transmittance) * sw)
        return np.concatenate(parts)

    best = None
    starts = [tuple(p[1] for p in _PROSPECT_PARAMETERS), *_PROSPECT_STARTS]
    for x0 in starts:
        fit = least_squares(res, np.array(x0), bounds=(lo, hi), x_scale=scale)
        if best is None or fit.cost < best.cost:
            best = fit
    r, t = _prospect(best.x, w)
    names = [p[0] for p in _PROSPECT_PARAMETERS]
    return {
        "values": dict(zip(names, map(float, best.x))),
        "reflectance": r,
        "transmittance": t,
        "seconds": time.perf_counter() - t0,
    }


def _predict(leaf: Any, side: str, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The fitted leaf's exact spectrum with ``side`` toward the light, as fitted
    (the spectrophotometer's disk at 8 degrees)."""
    from phyllo.spectrophotometer import prepare

    s = prepare(leaf, side=side, wavelengths_nm=w).spectrum()[side]
    return np.asarray(s.reflectance), np.asarray(s.transmittance)


@dataclass
class LeafComparison:
    """One leaf's rows: ``rows[model]`` holds ``fit`` (each face's RMS of R and T in
    the per-face fits), ``both`` (phyllo models: each face's RMS in the two-face
    fit), ``predicted`` (each face's RMS predicted from the fit of the other face),
    and the seconds of each fit."""

    name: str
    rows: dict[str, dict[str, Any]] = field(default_factory=dict)
    fits: dict[str, Any] = field(default_factory=dict)


def _face_rms(face: MeasuredSpectrum, r: np.ndarray, t: np.ndarray) -> dict[str, float]:
    return {
        "reflectance": _rms(r, face.reflectance),
        "transmittance": _rms(t, face.transmittance),
    }


def compare_leaf(
    faces: MeasuredFaces,
    models: Sequence[str] = DEFAULT_MODELS,
    *,
    prospect: bool = True,
    free: str | None = None,
    threads: int | None = None,
) -> LeafComparison:
    """Every comparison of one leaf (see the module). A leaf measured on one face
    gets that face's per-face fits only (no two-face fit, nothing to predict)."""
    from phyllo.invert import invert

    out = LeafComparison(faces.name)
    w = faces.wavelength_nm
    two = len(faces.faces) == 2
    other = {"adaxial": "abaxial", "abaxial": "adaxial"}
    for model in models:
        row: dict[str, Any] = {"fit": {}, "both": {}, "predicted": {}, "seconds": {}}
        for side in faces.sides:
            fit = invert(faces, model=model, side=side, free=free, threads=threads)
            row["fit"][side] = fit.rms_sides[side]
            row["seconds"][side] = fit.seconds
            out.fits[f"{model}:{side}"] = fit
            if two:
                target = faces.face(other[side])
                r, t = _predict(fit.leaf, other[side], w)
                row["predicted"][other[side]] = _face_rms(target, r, t)
        if two:
            both = invert(faces, model=model, side="both", free=free, threads=threads)
            row["both"] = both.rms_sides
            row["seconds"]["both"] = both.seconds
            out.fits[f"{model}:both"] = both
        out.rows[model] = row
    if prospect:
        row = {"fit": {}, "predicted": {}, "seconds": {}}
        for side in faces.sides:
            face = faces.face(side)
            p = prospect_fit(face)
            row["fit"][side] = _face_rms(face, p["reflectance"], p["transmittance"])
            row["seconds"][side] = p["seconds"]
            if two:
                target = faces.face(other[side])
                row["predicted"][other[side]] = _face_rms(
                    target, p["reflectance"], p["transmittance"]
                )
            out.fits[f"{PROSPECT}:{side}"] = p
        row["both"] = row["fit"] if two else {}
        if two:
            row["seconds"]["both"] = sum(row["seconds"].values())
        out.rows[PROSPECT] = row
    return out


def _leaf_files(measured: str | os.PathLike[str]) -> list[Path]:
    p = Path(measured)
    if p.is_dir():
        files = sorted(x for x in p.glob("*.csv") if x.is_file())
        if not files:
            raise bad_input(
                f"invalid measured: {p} (a directory without *.csv files; allowed: "
                "a directory of measured CSV files, one or both faces each, or such a file)"
            )
        return files
    if p.is_file():
        return [p]
    raise bad_input(
        f"invalid measured: {p} (no such file or directory; allowed: a directory of "
        "measured CSV files, one or both faces each, or such a file)"
    )


def compare(
    measured: str | os.PathLike[str],
    models: Sequence[str] = DEFAULT_MODELS,
    *,
    prospect: bool = True,
    free: str | None = None,
    limit: int | None = None,
    threads: int | None = None,
    progress: Any = None,
    columns: Any = None,
    percent: bool = False,
) -> list[LeafComparison]:
    """:func:`compare_leaf` for every leaf of ``measured`` (a folder of measured
    CSV files, each one leaf's faces, or one file); every file is read and checked before any fit.
    ``limit``: the first ``limit`` leaves only. ``progress(i, n, name)`` is called
    before each leaf. ``columns`` and ``percent``: how the files are read
    (:func:`phyllo.measured.parse_measured`: their own column names, percent)."""
    from phyllo.invert import MODELS

    for m in models:
        if m not in MODELS:
            raise bad_input(f"invalid model: {m!r} (allowed: {', '.join(MODELS)})")
    files = _leaf_files(measured)
    if limit is not None:
        files = files[:limit]
    columns = column_mapping(columns)
    leaves = [read_measured_faces(f, columns=columns, percent=percent) for f in files]
    out = []
    for i, faces in enumerate(leaves):
        if progress is not None:
            progress(i, len(leaves), faces.name)
        out.append(
            compare_leaf(faces, models, prospect=prospect, free=free, threads=threads)
        )
    return out


def _median(values: Sequence[float]) -> float | None:
    """The median of the finite values, ``None`` where there are none (JSON's
    null: a comparison no leaf had)."""
    v = [x for x in values if x is not None and np.isfinite(x)]
    return float(np.median(v)) if v else None


def summary(results: Sequence[LeafComparison]) -> dict[str, dict[str, Any]]:
    """The median over leaves of every RMS and of the seconds, per model: ``{model:
    {"fit": {side: {reflectance, transmittance}}, "both": ..., "predicted": ...,
    "seconds": {adaxial, abaxial, both}, "leaves": n}}``; ``None`` where no leaf
    had it (one-face leaves: no two-face fit, no prediction, no abaxial face)."""
    out: dict[str, dict[str, Any]] = {}
    models = list(dict.fromkeys(m for r in results for m in r.rows))
    for model in models:
        rows = [r.rows[model] for r in results if model in r.rows]
        s: dict[str, Any] = {}
        for what in ("fit", "both", "predicted"):
            s[what] = {
                side: {
                    q: _median(
                        [row[what][side][q] for row in rows if side in row[what]]
                    )
                    for q in ("reflectance", "transmittance")
                }
                for side in SIDES
            }
        s["seconds"] = {
            k: _median([row["seconds"][k] for row in rows if k in row["seconds"]])
            for k in ("adaxial", "abaxial", "both")
        }
        s["leaves"] = len(rows)
        out[model] = s
    return out


def _cell(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def markdown(results: Sequence[LeafComparison]) -> str:
    """The summary as a Markdown table: one row per model, the median RMS of R and T
    per face for each comparison, and the median seconds of a two-face fit."""
    s = summary(results)
    head = (
        "| model | per-face fit R (ad / ab) | per-face fit T (ad / ab) | "
        "two-face fit R (ad / ab) | two-face fit T (ad / ab) | "
        "other face predicted R (ad / ab) | other face predicted T (ad / ab) | "
        "s per two-face fit |\n|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for model, v in s.items():

        def pair(what: str, q: str, v: dict[str, Any] = v) -> str:
            return " / ".join(_cell(v[what][side][q], 4) for side in SIDES)

        both = "-" if model == PROSPECT else pair("both", "reflectance")
        both_t = "-" if model == PROSPECT else pair("both", "transmittance")
        secs = _cell(v["seconds"]["both"], 2)
        if model == PROSPECT and v["seconds"]["both"] is not None:
            secs += " (two faces)"
        lines.append(
            f"| {model} | {pair('fit', 'reflectance')} | "
            f"{pair('fit', 'transmittance')} | {both} | {both_t} | "
            f"{pair('predicted', 'reflectance')} | "
            f"{pair('predicted', 'transmittance')} | {secs} |"
        )
    n = max((x["leaves"] for x in s.values()), default=0)
    return head + "\n".join(lines) + f"\n\nMedians over {n} leaves.\n"
