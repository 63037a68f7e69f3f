"""Exports of a leaf for renderers without a phyllo plugin.

:func:`export` writes, into one directory:

* the hemispherical reflectance and transmittance spectra (the paper's R and T:
  directional-hemispherical, measured by the spectrophotometer's disk emitter at 8
  degrees, solved by the exact estimator) as pbrt-v4 spectrum files
  (:func:`write_pbrt_spectrum`) for its ``diffusetransmission`` material, with a
  snippet of pbrt-v4 scene text that uses them, and as a CSV and a JSON table;
* the sRGB albedo colours under CIE D65 of the front (adaxial reflectance), the back
  (abaxial reflectance) and the transmission (adaxial transmittance)
  (:func:`srgb_colours`, colorimetry by colour-science);
* the tabulated BDF, a :class:`phyllo.BsdfTable` (incidence angles x exit patches x
  wavelengths), as a NumPy ``.npz`` with its axes and units (:func:`write_bdf_npz`,
  :func:`read_bdf_npz`);
* ``index.json``, what was written.

Every file is written atomically (a temporary file, then a rename), and only after
every computation succeeded. From the shell: ``phyllo export ...`` (which runs
``python -m phyllo.export ...``); ``--help`` lists the options.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import io
import json
import math
import os
import re
import sys
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

import phyllo
from phyllo._phyllo import Leaf
from phyllo.bsdf import Bsdf, BsdfTable
from phyllo.spectrophotometer import Spectrum, _format_number, write_atomic

if TYPE_CHECKING:
    import numpy.typing as npt

#: What :func:`export` can write.
WHAT = ("spectra", "colours", "bdf")

#: pbrt-v4's visible range (``Lambda_min``, ``Lambda_max``), nm: it samples
#: wavelengths there and reads a spectrum file as 0 outside its first and last
#: samples, so :func:`export` holds the end values out to these wavelengths.
PBRT_RANGE_NM = (360.0, 830.0)

#: The colorimetric integration range, nm: the CIE 1931 colour-matching functions
#: start at 360 nm and colour-science's CIE D65 ends at 780 nm.
COLOUR_RANGE_NM = (360.0, 780.0)

#: The wavelengths a spectrum must cover for :func:`srgb_colour`, nm; outside them
#: D65 times the colour-matching functions holds 0.18%, 0.04% and 0.29% of the
#: weight of X, Y and Z.
COLOUR_COVERAGE_NM = (400.0, 700.0)

#: The largest gap between a spectrum's samples inside :data:`COLOUR_COVERAGE_NM`
#: that :func:`srgb_colour` accepts, nm.
COLOUR_MAX_GAP_NM = 20.0

OBSERVER = "CIE 1931 2 Degree Standard Observer"
ILLUMINANT = "D65"

#: What the spectra are, for the files' descriptions.
SPECTRA_DESCRIPTION = (
    "Directional-hemispherical reflectance and transmittance (the paper's R and T, "
    "fractions 0-1) of the leaf with its adaxial (face) or abaxial (back) side toward "
    "the light, as phyllo's virtual spectrophotometer measures them: the disk emitter "
    "at a nominal 8 degrees of incidence and an integrating sphere, solved by the "
    "exact estimator (no rays; *_se is its discretisation error estimate)."
)

#: The columns of ``<name>-spectra.csv``: one row per wavelength.
CSV_COLUMNS = (
    "wavelength_nm",
    "adaxial_reflectance",
    "adaxial_reflectance_se",
    "adaxial_transmittance",
    "adaxial_transmittance_se",
    "abaxial_reflectance",
    "abaxial_reflectance_se",
    "abaxial_transmittance",
    "abaxial_transmittance_se",
)

#: The colours of :func:`srgb_colours`: name -> (side facing the light, quantity).
COLOURS = {
    "front": ("adaxial", "reflectance"),
    "back": ("abaxial", "reflectance"),
    "transmission": ("adaxial", "transmittance"),
}

#: Axes and units of the arrays of a :class:`phyllo.BsdfTable`, stored in the npz.
BDF_AXES: dict[str, tuple[tuple[str, ...], str]] = {
    "wavelengths_nm": (("wavelength",), "nm"),
    "incidence_deg": (("incidence",), "degree"),
    "theta_edges_deg": (("theta_edge",), "degree"),
    "phi_edges_deg": (("phi_edge",), "degree"),
    "brdf": (("side", "incidence", "theta", "phi", "wavelength"), "1/sr"),
    "btdf": (("side", "incidence", "theta", "phi", "wavelength"), "1/sr"),
    "pdf_reflect": (("side", "incidence", "theta", "phi"), "1/sr"),
    "pdf_transmit": (("side", "incidence", "theta", "phi"), "1/sr"),
    "reflectance": (("side", "incidence", "wavelength"), "1"),
    "transmittance": (("side", "incidence", "wavelength"), "1"),
}

BDF_CONVENTIONS = (
    "Local frame: z is the adaxial normal; directions point away from the surface; "
    "the leaf is isotropic about z. side: the side of the light (0 adaxial, 1 "
    "abaxial). incidence: the polar angle of the light from its side's normal. theta: "
    "exit polar bands between theta_edges_deg, 0 along the normal of the exit "
    "hemisphere (the light's side for brdf, the other side for btdf). phi: exit "
    "azimuth bins between phi_edges_deg, relative to the plane of incidence, 0 the "
    "forward (specular) direction. brdf and btdf are values at the patch centres, "
    "interpolated bilinearly in (theta, phi) between centres (constant beyond the first "
    "and last band centre) and linearly in incidence and wavelength; so interpolated, "
    "they integrate (times cos theta) to reflectance and transmittance "
    "(phyllo.BsdfTable.integration_weights_sr). pdf_reflect and pdf_transmit are the "
    "densities of sampled exit directions, constant within a patch."
)

BDF_FORMAT = "phyllo-bdf-npz"
BDF_FORMAT_VERSION = 1

_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]*")


# --- pbrt-v4 spectrum files -------------------------------------------------------


def _check_increasing(field: str, w: np.ndarray, allowed: str) -> None:
    step = np.flatnonzero(np.diff(w) <= 0)
    if len(step):
        i = step[0]
        raise ValueError(
            f"invalid {field}: {w[i + 1]:g} nm after {w[i]:g} nm (allowed: {allowed})"
        )


def _float_text(x: float) -> str:
    """``repr`` of a float: the shortest text that reads back to the same double."""
    return repr(float(x))


def _pbrt_spectrum_text(
    wavelengths_nm: npt.ArrayLike,
    values: npt.ArrayLike,
    comment: str | None = None,
    extend_to_nm: tuple[float, float] | None = None,
) -> str:
    w = np.asarray(wavelengths_nm, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if w.ndim != 1 or len(w) == 0:
        raise ValueError(
            f"invalid wavelengths_nm: shape {w.shape} (allowed: 1-D, at least one)"
        )
    if v.shape != w.shape:
        raise ValueError(
            f"invalid values: shape {v.shape} (allowed: {w.shape}, one per wavelength)"
        )
    if not (np.all(np.isfinite(w)) and np.all(w > 0)):
        bad = float(w[~(np.isfinite(w) & (w > 0))][0])
        raise ValueError(f"invalid wavelengths_nm: {bad} (allowed: finite numbers > 0)")
    _check_increasing("wavelengths_nm", w, "strictly increasing, as pbrt-v4 requires")
    if not np.all(np.isfinite(v)):
        bad = float(v[~np.isfinite(v)][0])
        raise ValueError(f"invalid values: {bad} (allowed: finite numbers)")
    if extend_to_nm is not None:
        lo, hi = (float(x) for x in extend_to_nm)
        if w[0] > lo:
            w, v = np.concatenate([[lo], w]), np.concatenate([[v[0]], v])
        if w[-1] < hi:
            w, v = np.concatenate([w, [hi]]), np.concatenate([v, [v[-1]]])
    lines = []
    if comment:
        lines += [f"# {line}".rstrip() for line in comment.splitlines()]
    # pbrt-v4's ReadFloatFile: numbers separated by white space, '#' comments to the
    # end of the line; a number must be followed by a character (here the newline).
    lines += [f"{_float_text(a)} {_float_text(b)}" for a, b in zip(w, v)]
    return "\n".join(lines) + "\n"


def write_pbrt_spectrum(
    path: str | os.PathLike[str],
    wavelengths_nm: npt.ArrayLike,
    values: npt.ArrayLike,
    *,
    comment: str | None = None,
    extend_to_nm: tuple[float, float] | None = None,
) -> None:
    """Write a pbrt-v4 spectrum file: one ``wavelength_nm value`` pair a line.

    pbrt-v4 reads it with ``"spectrum reflectance" "FILE"`` (``ReadFloatFile``:
    numbers separated by white space, ``#`` starts a comment to the end of the line;
    the wavelengths must increase strictly) as a piecewise-linear spectrum that is 0
    outside its first and last wavelength. Numbers are written at full precision
    (``repr``), so :func:`read_pbrt_spectrum` gets the same doubles back.

    ``comment`` lines go first, each after ``# ``. With ``extend_to_nm=(lo, hi)``
    the first value is repeated at ``lo`` nm and the last at ``hi`` nm where the
    samples do not reach them (pbrt-v4 samples 360-830 nm: :data:`PBRT_RANGE_NM`).
    Written atomically. ``ValueError`` for wavelengths that are not finite, positive
    and strictly increasing, or values that are not finite.
    """
    text = _pbrt_spectrum_text(wavelengths_nm, values, comment, extend_to_nm)
    write_atomic(path, text.encode("ascii"))


def read_pbrt_spectrum(
    path: str | os.PathLike[str],
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Read a pbrt-v4 spectrum file: ``(wavelengths_nm, values)``, float64 arrays.

    ``OSError`` if it cannot be read; ``ValueError`` if it is not pairs of numbers
    with strictly increasing wavelengths.
    """
    with open(path, encoding="ascii", errors="replace") as f:
        text = f.read()
    numbers: list[float] = []
    for n, line in enumerate(text.splitlines(), start=1):
        for token in line.split("#", 1)[0].split():
            try:
                x = float(token)
            except ValueError:
                x = math.nan
            if not math.isfinite(x) or token[0] not in "0123456789.+-":
                raise ValueError(
                    f"invalid pbrt spectrum file {os.fspath(path)}: line {n}: "
                    f"{token!r} (allowed: numbers)"
                )
            numbers.append(x)
    if not numbers or len(numbers) % 2:
        raise ValueError(
            f"invalid pbrt spectrum file {os.fspath(path)}: {len(numbers)} numbers "
            "(allowed: wavelength-value pairs, at least one)"
        )
    a = np.array(numbers, dtype=np.float64).reshape(-1, 2)
    if np.any(np.diff(a[:, 0]) <= 0):
        raise ValueError(
            f"invalid pbrt spectrum file {os.fspath(path)}: wavelengths not strictly "
            "increasing"
        )
    return a[:, 0].copy(), a[:, 1].copy()


# --- colours ----------------------------------------------------------------------


def _colour() -> Any:
    """colour-science, imported quietly (it warns that SciPy is missing, which the
    calls here do not need)."""
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*SciPy")
            import colour
    except ImportError:
        raise ImportError(
            "the colours need colour-science: pip install 'colour-science>=0.4' "
            "(or pip install 'phyllo[colour]')"
        ) from None
    return colour


@functools.lru_cache(maxsize=1)
def _colorimetry() -> tuple[Any, Any, Any]:
    """The spectral shape (360-780 nm every 1 nm), the CIE 1931 CMFs and CIE D65 on
    it (D65 interpolated linearly between its 5-nm values, as CIE 15 recommends)."""
    colour = _colour()
    lo, hi = COLOUR_RANGE_NM
    shape = colour.SpectralShape(lo, hi, 1)
    cmfs = colour.MSDS_CMFS[OBSERVER].copy().align(shape)
    d65 = colour.SDS_ILLUMINANTS[ILLUMINANT].copy()
    d65.interpolator = colour.LinearInterpolator
    return shape, cmfs, d65.align(shape)


def colorimetry() -> dict[str, str]:
    """How :func:`srgb_colour` computes a colour, in words (for the files)."""
    lo, hi = COLOUR_RANGE_NM
    return {
        "observer": OBSERVER,
        "illuminant": f"CIE {ILLUMINANT}",
        "colourspace": "sRGB (IEC 61966-2-1), D65 white: no chromatic adaptation",
        "integration": (
            f"colour.sd_to_XYZ, method 'Integration', {lo:g}-{hi:g} nm every 1 nm; "
            "XYZ scaled so that a perfect reflecting diffuser has Y = 1"
        ),
        "interpolation": (
            "linear between the leaf's samples (as pbrt-v4 reads a spectrum file)"
        ),
        "extrapolation": (
            f"the first and last values held constant out to {lo:g} and {hi:g} nm "
            "(D65 x CMFs outside 400-700 nm: 0.18%, 0.04%, 0.29% of X, Y, Z)"
        ),
        "srgb_linear": "XYZ to linear sRGB, not clipped (may leave [0, 1])",
        "srgb": "linear sRGB clipped to [0, 1] and gamma-encoded (sRGB transfer)",
        "library": f"colour-science {_colour().__version__}",
    }


def srgb_colour(wavelengths_nm: npt.ArrayLike, values: npt.ArrayLike) -> dict[str, Any]:
    """The colour of a reflectance (or transmittance) spectrum under CIE D65.

    The spectrum (fractions, at ``wavelengths_nm`` nm, which must cover 400-700 nm
    with gaps of at most 20 nm) is interpolated linearly, held constant beyond its
    ends out to 360 and 780 nm, and integrated every 1 nm against the CIE 1931 2
    degree colour-matching functions times CIE D65 (``colour.sd_to_XYZ``); Y = 1 for
    a perfect reflecting diffuser. Returns ``{"xyz": [X, Y, Z], "srgb_linear": [r,
    g, b], "srgb": [R, G, B], "srgb_8bit": [0-255 x 3], "hex": "#rrggbb",
    "clipped": bool}``: ``srgb_linear`` as ``colour.XYZ_to_sRGB`` gives it (D65 is
    sRGB's white, so no adaptation), ``srgb`` clipped to [0, 1] and gamma-encoded,
    ``clipped`` whether the clipping changed anything. Needs colour-science.
    """
    w = np.asarray(wavelengths_nm, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if w.ndim != 1 or len(w) < 2:
        raise ValueError(
            f"invalid wavelengths_nm: shape {w.shape} (allowed: 1-D, at least two)"
        )
    if v.ndim == 0:
        v = np.full(w.shape, float(v))
    if v.shape != w.shape:
        raise ValueError(
            f"invalid values: shape {v.shape} (allowed: {w.shape}, one per wavelength)"
        )
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(v))):
        raise ValueError("invalid spectrum: not finite (allowed: finite numbers)")
    order = np.argsort(w)
    w, v = w[order], v[order]
    lo, hi = COLOUR_COVERAGE_NM
    # The samples that bracket 400-700 nm and those inside: no gap too wide.
    first = w[w <= lo].max(initial=-np.inf)
    last = w[w >= hi].min(initial=np.inf)
    gaps = np.diff(np.concatenate([[first], w[(w > lo) & (w < hi)], [last]]))
    if np.any(np.diff(w) <= 0) or not np.all(gaps <= COLOUR_MAX_GAP_NM):
        raise ValueError(
            f"invalid wavelengths for colours: {_span(w)} (allowed: distinct "
            f"wavelengths covering {lo:g}-{hi:g} nm with gaps of at most "
            f"{COLOUR_MAX_GAP_NM:g} nm)"
        )
    colour = _colour()
    shape, cmfs, d65 = _colorimetry()
    sd = colour.SpectralDistribution(
        v,
        w,
        interpolator=colour.LinearInterpolator,
        extrapolator=colour.Extrapolator,
        extrapolator_kwargs={"method": "Constant", "left": None, "right": None},
    )
    sd = sd.align(shape)
    xyz = np.asarray(colour.sd_to_XYZ(sd, cmfs, d65, method="Integration")) / 100.0
    linear = np.asarray(colour.XYZ_to_sRGB(xyz, apply_cctf_encoding=False))
    clipped = np.clip(linear, 0.0, 1.0)
    encoded = np.asarray(colour.models.eotf_inverse_sRGB(clipped))
    eight = np.rint(encoded * 255.0).astype(int)
    return {
        "xyz": [float(x) for x in xyz],
        "srgb_linear": [float(x) for x in linear],
        "srgb": [float(x) for x in encoded],
        "srgb_8bit": [int(x) for x in eight],
        "hex": "#" + "".join(f"{x:02x}" for x in eight),
        "clipped": bool(np.any(clipped != linear)),
    }


def srgb_colours(spectrum: Spectrum) -> dict[str, Any]:
    """The sRGB albedo colours of a leaf under CIE D65 (:func:`srgb_colour`).

    ``spectrum`` must have both sides (``phyllo.spectrum(leaf, side="both")``).
    Returns ``{"colorimetry": {...}, "front": {...}, "back": {...},
    "transmission": {...}}``: front is the adaxial reflectance, back the abaxial
    reflectance, transmission the adaxial transmittance, each the dict of
    :func:`srgb_colour` with ``"spectrum"`` saying which it is.
    """
    missing = [s for s in ("adaxial", "abaxial") if s not in spectrum]
    if missing:
        raise ValueError(
            f"invalid spectrum: no {' or '.join(missing)} side (allowed: a spectrum "
            'of both sides, side="both")'
        )
    out: dict[str, Any] = {"colorimetry": colorimetry()}
    for name, (side, quantity) in COLOURS.items():
        s = spectrum[side]
        out[name] = {
            "spectrum": f"{side} {quantity}",
            **srgb_colour(s.wavelength_nm, getattr(s, quantity)),
        }
    return out


def _span(w: np.ndarray) -> str:
    if len(w) == 0:
        return "no wavelengths"
    if len(w) <= 6:
        return ", ".join(f"{x:g}" for x in w) + " nm"
    return f"{len(w)} wavelengths, {w.min():g}-{w.max():g} nm"


# --- spectral tables --------------------------------------------------------------


def spectra_csv(spectrum: Spectrum) -> str:
    """The spectral table of both sides: :data:`CSV_COLUMNS`, one row per
    wavelength, numbers as the CLI writes them (the shortest text that reads back
    exactly)."""
    a, b = spectrum["adaxial"], spectrum["abaxial"]
    if not np.array_equal(a.wavelength_nm, b.wavelength_nm):
        raise ValueError(
            "invalid spectrum: the sides have different wavelengths (allowed: the same)"
        )
    cols = [a.wavelength_nm]
    for s in (a, b):
        cols += [s.reflectance, s.reflectance_se, s.transmittance, s.transmittance_se]
    lines = [",".join(CSV_COLUMNS)]
    lines += [",".join(map(_format_number, row)) for row in zip(*cols)]
    return "\n".join(lines) + "\n"


def spectra_json(spectrum: Spectrum) -> dict[str, Any]:
    """The JSON object of ``phyllo spectrum --format json`` (readable by
    :meth:`phyllo.Spectrum.from_json`) with a ``description`` and ``units``."""
    return {
        "description": SPECTRA_DESCRIPTION,
        "units": {
            "wavelength_nm": "nm",
            "reflectance, transmittance, absorptance, *_se": "fraction (0-1)",
        },
        **spectrum.to_json(),
    }


# --- the tabulated BDF ------------------------------------------------------------


def _table_fields(
    table: BsdfTable,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """A table's array fields and its other (JSON) fields."""
    if not isinstance(table, BsdfTable):
        kind = type(table).__name__
        raise ValueError(f"invalid table: a {kind} (allowed: a phyllo.BsdfTable)")  # noqa: TRY004
    names = [f.name for f in dataclasses.fields(table)]
    arrays: dict[str, np.ndarray] = {}
    other: dict[str, Any] = {}
    for n in names:
        value = getattr(table, n)
        if isinstance(value, np.ndarray):
            arrays[n] = value
        else:
            other[n] = value
    missing = [n for n in BDF_AXES if n not in arrays]
    if missing:
        raise ValueError(
            f"invalid table: no array {missing[0]!r} (allowed: a phyllo.BsdfTable)"
        )
    sizes: dict[str, int] = {"side": 2}
    sizes["wavelength"] = len(arrays["wavelengths_nm"])
    sizes["incidence"] = len(arrays["incidence_deg"])
    sizes["theta"] = len(arrays["theta_edges_deg"]) - 1
    sizes["phi"] = len(arrays["phi_edges_deg"]) - 1
    sizes["theta_edge"], sizes["phi_edge"] = sizes["theta"] + 1, sizes["phi"] + 1
    for n, (axes, _) in BDF_AXES.items():
        want = tuple(sizes[a] for a in axes)
        if arrays[n].shape != want:
            raise ValueError(
                f"invalid table.{n}: shape {arrays[n].shape} (allowed: {want}, "
                f"axes {', '.join(axes)})"
            )
    return arrays, other


def _bdf_npz_bytes(table: BsdfTable) -> bytes:
    arrays, other = _table_fields(table)
    metadata = {
        "format": BDF_FORMAT,
        "version": BDF_FORMAT_VERSION,
        "description": (
            "phyllo's tabulated BDF of a leaf (phyllo.BsdfTable); "
            "phyllo.export.read_bdf_npz reads it back"
        ),
        "conventions": BDF_CONVENTIONS,
        "sides": ["adaxial", "abaxial"],
        "axes": {n: list(a) for n, (a, _) in BDF_AXES.items() if n in arrays},
        "units": {n: u for n, (_, u) in BDF_AXES.items() if n in arrays},
        "fields": other,
        "phyllo_version": phyllo.__version__,
    }
    try:
        text = json.dumps(metadata, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise ValueError(f"invalid table: a field is not plain JSON ({e})") from None
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        metadata=np.array(text),
        side=np.array(["adaxial", "abaxial"]),
        **{n: np.ascontiguousarray(a) for n, a in arrays.items()},
    )
    return buf.getvalue()


def write_bdf_npz(path: str | os.PathLike[str], table: BsdfTable) -> None:
    """Write a :class:`phyllo.BsdfTable` as a compressed NumPy ``.npz``, atomically.

    Entries: every array of the table under its field name (float64, shapes as in
    :data:`BDF_AXES`), ``side`` (``["adaxial", "abaxial"]``, axis 0 of the per-side
    arrays) and ``metadata``, a JSON string: ``format``, ``version``,
    ``conventions`` (the frame and angles in words), ``axes`` and ``units`` per
    array, ``fields`` (the table's other fields: ``leaf``, ``rays``, ``seed``).
    Read it with ``numpy.load(path)`` (no pickles) or :func:`read_bdf_npz`.
    """
    write_atomic(path, _bdf_npz_bytes(table))


def read_bdf_npz(path: str | os.PathLike[str]) -> BsdfTable:
    """Read a file of :func:`write_bdf_npz` back into a :class:`phyllo.BsdfTable`.

    ``OSError`` if it cannot be read; ``ValueError`` if it is not such a file.
    """
    where = os.fspath(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            entries = {n: z[n] for n in z.files}
    except (ValueError, EOFError) as e:
        raise ValueError(f"invalid bdf file {where}: not an npz ({e})") from None
    try:
        metadata = json.loads(str(entries.pop("metadata")))
    except (KeyError, json.JSONDecodeError):
        raise ValueError(
            f"invalid bdf file {where}: no metadata (allowed: a file of "
            "phyllo.export.write_bdf_npz)"
        ) from None
    if not isinstance(metadata, dict) or metadata.get("format") != BDF_FORMAT:
        raise ValueError(
            f"invalid bdf file {where}: format {metadata.get('format')!r} "
            f"(allowed: {BDF_FORMAT!r})"
        )
    if metadata.get("version") != BDF_FORMAT_VERSION:
        raise ValueError(
            f"invalid bdf file {where}: version {metadata.get('version')!r} "
            f"(allowed: {BDF_FORMAT_VERSION})"
        )
    entries.pop("side", None)
    for a in entries.values():
        a.setflags(write=False)  # as a table's arrays are
    try:
        return BsdfTable(**entries, **metadata.get("fields", {}))
    except TypeError as e:
        raise ValueError(f"invalid bdf file {where}: {e}") from None


# --- the export -------------------------------------------------------------------


_PBRT_SNIPPET = """\
# pbrt-v4 materials for the {model} leaf {name!r} (phyllo {version}, phyllo export).
# reflectance and transmittance: the leaf's directional-hemispherical R and T (the
# spectrophotometer's disk emitter at 8 degrees) with the adaxial face or the abaxial
# back toward the light. pbrt-v4's diffusetransmission is Lambertian and the same
# from both sides: use the material of the side that faces the light in the scene
# (adaxial for a leaf lit from above). pbrt-v4 finds the .spd files relative to the
# scene file's directory; their end values are held out to {lo:g}-{hi:g} nm, as it
# reads 0 outside a file's samples.

MakeNamedMaterial "{name}-adaxial"
    "string type" "diffusetransmission"
    "spectrum reflectance" "{name}-adaxial-reflectance.spd"
    "spectrum transmittance" "{name}-adaxial-transmittance.spd"

MakeNamedMaterial "{name}-abaxial"
    "string type" "diffusetransmission"
    "spectrum reflectance" "{name}-abaxial-reflectance.spd"
    "spectrum transmittance" "{name}-abaxial-transmittance.spd"

# Then, before a shape: NamedMaterial "{name}-adaxial"
# Or, without a name:
# Material "diffusetransmission"
#     "spectrum reflectance" "{name}-adaxial-reflectance.spd"
#     "spectrum transmittance" "{name}-adaxial-transmittance.spd"
"""


def _pbrt_snippet(name: str, leaf: Mapping[str, Any]) -> str:
    lo, hi = PBRT_RANGE_NM
    model = leaf.get("model", "?")
    return _PBRT_SNIPPET.format(
        model=model, name=name, version=phyllo.__version__, lo=lo, hi=hi
    )


def _check_what(what: Iterable[str] | str) -> tuple[str, ...]:
    items = [what] if isinstance(what, str) else list(what)
    items = [w.strip() for i in items for w in i.split(",")]
    bad = [w for w in items if w not in WHAT]
    if bad or not items:
        raise ValueError(
            f"invalid what: {','.join(items)!r} (allowed: one or more of "
            f"{', '.join(WHAT)}, comma-separated)"
        )
    return tuple(w for w in WHAT if w in items)


def _check_name(name: str) -> str:
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ValueError(
            f"invalid name: {name!r} (allowed: letters, digits, '.', '_' and '-', "
            "not starting with '.' or '-')"
        )
    return name


def _check_out_dir(out_dir: str | os.PathLike[str]) -> Path:
    d = Path(out_dir)
    if d.exists() and not d.is_dir():
        raise ValueError(f"invalid output directory: {d} is not a directory")
    parent = d.absolute().parent
    if not d.exists() and not parent.is_dir():
        raise ValueError(
            f"invalid output directory: {d} (allowed: a directory, created if "
            f"missing, in an existing one; {parent} does not exist)"
        )
    return d


def export(
    leaf: Leaf,
    out_dir: str | os.PathLike[str],
    *,
    name: str = "leaf",
    wavelengths_nm: float | Sequence[float] | npt.ArrayLike | None = None,
    what: Iterable[str] | str = WHAT,
    bdf_wavelengths_nm: float | Sequence[float] | npt.ArrayLike | None = None,
    bdf_incidence_deg: float | Sequence[float] | npt.ArrayLike | None = None,
    bdf_patches: str = "18x36",
    bdf_rays: int | None = None,
    seed: int = 0,
    threads: int | None = None,
) -> dict[str, Any]:
    """Write a leaf's exports for renderers into ``out_dir`` and return the index.

    Parameters
    ----------
    leaf
        The :class:`~phyllo.Leaf`.
    out_dir
        The directory (created if missing, inside an existing one).
    name
        The files' prefix: ``<name>-adaxial-reflectance.spd`` and so on.
    wavelengths_nm
        The spectra's wavelengths, nm, strictly increasing; default the model's grid.
        The colours need 400-700 nm with gaps of at most 20 nm.
    what
        Any of ``"spectra"`` (four pbrt-v4 ``.spd`` files, ``<name>-spectra.csv``,
        ``<name>-spectra.json``, ``<name>-pbrt.txt``), ``"colours"``
        (``<name>-colours.json``) and ``"bdf"`` (``<name>-bdf.npz``); default all.
    bdf_wavelengths_nm, bdf_incidence_deg, bdf_patches, bdf_rays, seed, threads
        The BDF table's arguments (``phyllo.Bsdf``): wavelengths (nm), angles of
        incidence (degrees from the normal), exit patches ``"THETAxPHI"`` (polar
        bands over both hemispheres x azimuth bins), rays and the seed of its random
        streams; ``threads`` also for the spectra. Defaults: ``phyllo.Bsdf``'s.

    Returns
    -------
    dict
        The object written to ``index.json``: the leaf, the settings and
        ``files``, a list of ``{"file", "content"}``.

    Raises
    ------
    ValueError
        For a bad argument (one line naming it); nothing is written then.
    """
    what = _check_what(what)
    name = _check_name(name)
    out = _check_out_dir(out_dir)
    files: dict[str, tuple[bytes, str]] = {}
    index: dict[str, Any] = {
        "description": f"phyllo export of the leaf {name!r} for renderers",
        "phyllo_version": phyllo.__version__,
        "leaf": leaf.to_dict(),
    }
    if "spectra" in what or "colours" in what:
        spec = phyllo.spectrum(
            leaf,
            side="both",
            wavelengths_nm=wavelengths_nm,
            estimator="exact",
            threads=threads,
        )
        w = spec["adaxial"].wavelength_nm
        _check_increasing("wavelengths", w, "strictly increasing")
        index["spectra"] = {"description": SPECTRA_DESCRIPTION, **spec.instrument}
        if "colours" in what:
            colours = srgb_colours(spec)  # checks the coverage before anything else
        if "spectra" in what:
            lo, hi = PBRT_RANGE_NM
            ends = [f"the first at {lo:g} nm"] if w[0] > lo else []
            ends += [f"the last at {hi:g} nm"] if w[-1] < hi else []
            held = ""
            if ends:
                held = (
                    f" Value repeated: {' and '.join(ends)} (pbrt-v4 reads 0 outside "
                    "a file's samples)."
                )
            for side in ("adaxial", "abaxial"):
                s = spec[side]
                for quantity in ("reflectance", "transmittance"):
                    comment = (
                        f"phyllo {phyllo.__version__}: {name}, {side} side toward "
                        f"the light, hemispherical {quantity} (fraction)\n"
                        f"{SPECTRA_DESCRIPTION}\n"
                        f"Samples: {_span(s.wavelength_nm)}.{held}\n"
                        "wavelength_nm value"
                    )
                    text = _pbrt_spectrum_text(
                        s.wavelength_nm,
                        getattr(s, quantity),
                        comment=comment,
                        extend_to_nm=PBRT_RANGE_NM,
                    )
                    files[f"{name}-{side}-{quantity}.spd"] = (
                        text.encode("ascii"),
                        f"pbrt-v4 spectrum file: {side} hemispherical {quantity}",
                    )
            files[f"{name}-spectra.csv"] = (
                spectra_csv(spec).encode(),
                "spectral table, one row per wavelength: " + ", ".join(CSV_COLUMNS),
            )
            files[f"{name}-spectra.json"] = (
                (json.dumps(spectra_json(spec), indent=1) + "\n").encode(),
                "the spectra as phyllo spectrum --format json writes them",
            )
            files[f"{name}-pbrt.txt"] = (
                _pbrt_snippet(name, spec.leaf).encode(),
                "pbrt-v4 diffusetransmission materials using the .spd files",
            )
        if "colours" in what:
            obj = {
                "description": (
                    "sRGB albedo colours under CIE D65: front = adaxial reflectance, "
                    "back = abaxial reflectance, transmission = adaxial transmittance"
                ),
                "leaf": spec.leaf,
                "instrument": spec.instrument,
                **colours,
            }
            files[f"{name}-colours.json"] = (
                (json.dumps(obj, indent=1) + "\n").encode(),
                "sRGB colours (linear, gamma-encoded, 8-bit hex) and XYZ under D65",
            )
    if "bdf" in what:
        kwargs: dict[str, Any] = {
            "wavelengths_nm": bdf_wavelengths_nm,
            "incidence_deg": bdf_incidence_deg,
            "patches": bdf_patches,
            "rays": bdf_rays,
            "seed": seed,
            "threads": threads,
        }
        table = Bsdf(leaf, **kwargs).table
        files[f"{name}-bdf.npz"] = (
            _bdf_npz_bytes(table),
            (
                "tabulated BRDF/BTDF (side x incidence x theta x phi x wavelength, "
                "1/sr) with its axes; phyllo.export.read_bdf_npz reads it"
            ),
        )
        index["bdf"] = {
            "patches": bdf_patches,
            "rays": int(table.rays),
            "seed": int(table.seed),
            "wavelengths_nm": [float(x) for x in table.wavelengths_nm],
            "incidence_deg": [float(x) for x in table.incidence_deg],
        }
    index["files"] = [{"file": f, "content": c} for f, (_, c) in files.items()]
    out.mkdir(exist_ok=True)
    for f, (data, _) in files.items():
        write_atomic(out / f, data)
    write_atomic(out / "index.json", (json.dumps(index, indent=1) + "\n").encode())
    return index


# --- the command line -------------------------------------------------------------


def parse_grid(field: str, text: str) -> list[float]:
    """``START:END:STEP`` (END included) or a comma-separated list, as ``phyllo
    spectrum --wavelengths`` reads it; ``ValueError`` naming ``field``."""

    def number(what: str, s: str) -> float:
        try:
            return float(s.strip())
        except ValueError:
            raise ValueError(f"invalid {what}: {s!r} (allowed: a number)") from None

    if ":" in text:
        parts = text.split(":")
        bad = f"invalid {field}: {text!r}"
        if len(parts) != 3:
            raise ValueError(f"{bad} (allowed: START:END:STEP, END included)")
        start, end, step = (
            number(f"{field} {k}", p) for k, p in zip(("START", "END", "STEP"), parts)
        )
        if not all(math.isfinite(x) for x in (start, end, step)):
            raise ValueError(f"{bad} (allowed: finite numbers)")
        if step <= 0:
            raise ValueError(f"{bad} (allowed: STEP > 0)")
        if end < start:
            raise ValueError(f"{bad} (allowed: END >= START)")
        n = math.floor((end - start) / step + 1e-9) + 1
        if n > 1_000_000:
            raise ValueError(f"{bad} (allowed: at most 1,000,000 values)")
        return [start + step * i for i in range(n)]
    return [number(field, p) for p in text.split(",")]


def _count(field: str) -> Any:
    def parse(s: str) -> int:
        try:
            n = int(s.strip())
        except ValueError:
            n = 0
        if n < 1:
            raise argparse.ArgumentTypeError(
                f"invalid {field}: {s} (allowed: an integer >= 1)"
            )
        return n

    return parse


def _seed(s: str) -> int:
    try:
        n = int(s.strip())
    except ValueError:
        n = -1
    if not 0 <= n < 2**64:
        raise argparse.ArgumentTypeError(
            f"invalid seed: {s} (allowed: an integer in [0, 2^64))"
        )
    return n


def _grid(field: str) -> Any:
    def parse(s: str) -> list[float]:
        try:
            return parse_grid(field, s)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    return parse


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad input in one line (exit 2), like the Rust CLI."""

    def error(self, message: str) -> Any:
        message = re.sub(r"^argument [^:]+: ", "", message)
        self.exit(2, f"phyllo export: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="phyllo export",
        description=(
            "Export a leaf for renderers without a phyllo plugin: its hemispherical "
            "reflectance and transmittance as pbrt-v4 spectrum files (for the "
            "diffusetransmission material) and as a CSV/JSON table, its sRGB albedo "
            "colours under D65, and its tabulated BDF as a NumPy .npz. Files go into "
            "DIR, written atomically after every computation succeeded; index.json "
            "lists them."
        ),
        epilog=(
            "Files: NAME-{adaxial,abaxial}-{reflectance,transmittance}.spd, "
            "NAME-spectra.csv, NAME-spectra.json, NAME-pbrt.txt (spectra); "
            "NAME-colours.json (colours); NAME-bdf.npz (bdf); index.json. The spectra "
            "are directional-hemispherical, from the spectrophotometer's disk emitter "
            "at 8 degrees, solved by the exact estimator (milliseconds). Bad input: "
            "one line on stderr, exit code 2, no file written."
        ),
    )
    leaf = p.add_mutually_exclusive_group(required=True)
    leaf.add_argument(
        "--preset",
        metavar="NAME",
        help="a preset leaf (phyllo presets), e.g. soybean-1997",
    )
    leaf.add_argument(
        "--leaf",
        metavar="FILE",
        help="a leaf file: TOML with a `model` key, or a reference ABM-B/ABM-U JSON "
        "sample file with --model",
    )
    p.add_argument(
        "--model",
        choices=("abmb", "abmu"),
        help="the model of a JSON sample file given with --leaf: abmb (bifacial) or "
        "abmu (unifacial; the file's palisade ratio is ignored)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        required=True,
        help="output directory (created if missing)",
    )
    p.add_argument(
        "--name",
        help="prefix of the files (default the preset's name or the leaf file's stem)",
    )
    p.add_argument(
        "--wavelengths",
        metavar="NM",
        type=_grid("wavelengths"),
        help="wavelengths of the spectra and colours in nm: START:END:STEP (END "
        "included) or a list 450,550,680, increasing; default the model's grid "
        "(400:700:5 for abm97). Colours need 400-700 nm with gaps <= 20 nm.",
    )
    p.add_argument(
        "--what",
        metavar="LIST",
        default=",".join(WHAT),
        help="what to write, comma-separated: spectra, colours, bdf (default all)",
    )
    p.add_argument(
        "--bdf-wavelengths",
        metavar="NM",
        type=_grid("bdf-wavelengths"),
        help="wavelengths of the BDF table in nm, as --wavelengths (default "
        "phyllo.Bsdf's)",
    )
    p.add_argument(
        "--bdf-incidence",
        metavar="DEG",
        type=_grid("bdf-incidence"),
        help="angles of incidence of the BDF table, degrees from the normal of the "
        "light's side in [0, 90): START:END:STEP or a list (default phyllo.Bsdf's)",
    )
    p.add_argument(
        "--bdf-patches",
        metavar="THETAxPHI",
        default="18x36",
        help="exit patches of the BDF table: polar bands over both hemispheres x "
        "azimuth bins (default 18x36: ten-degree patches)",
    )
    p.add_argument(
        "--bdf-rays",
        metavar="N",
        type=_count("bdf-rays"),
        help="rays per side, incidence and wavelength of the BDF table (default "
        "phyllo.Bsdf's)",
    )
    p.add_argument(
        "--seed",
        type=_seed,
        default=0,
        metavar="S",
        help="seed of the BDF table's random streams: the same seed gives the same "
        "numbers on any number of threads (default 0)",
    )
    p.add_argument(
        "--threads",
        metavar="N",
        type=_count("threads"),
        help="worker threads (default all cores)",
    )
    return p


def _load_leaf(args: argparse.Namespace) -> tuple[Leaf, str]:
    """The leaf and its default name, by the rules of ``phyllo spectrum``."""
    if args.preset is not None:
        if args.model is not None:
            raise ValueError(
                "invalid --model: it applies only to a reference JSON sample file "
                "given with --leaf (a preset has its model)"
            )
        return Leaf.preset(args.preset), args.preset
    path = Path(args.leaf)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        why = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
        raise ValueError(f"cannot read leaf file {path}: {why}") from None
    is_json = path.suffix.lower() == ".json" or text.lstrip().startswith("{")
    if is_json and args.model is None:
        raise ValueError(
            f"missing --model for {path}: a reference JSON sample file does not say "
            "its model (allowed: --model abmb or --model abmu)"
        )
    if not is_json and args.model is not None:
        raise ValueError(
            f"invalid --model: it applies only to a reference JSON sample file; {path} "
            "is a TOML leaf file, whose `model` key names its model"
        )
    if is_json:
        leaf = Leaf.from_file(path, model=args.model)
    else:
        leaf = Leaf.from_toml(text, source=str(path))
    return leaf, path.stem


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m phyllo.export ARGS`` (``phyllo export ARGS``); returns the exit
    status: 0, 2 for bad input (one line on stderr), 1 if writing failed."""
    args = _parser().parse_args(argv)
    try:
        leaf, default_name = _load_leaf(args)
        index = export(
            leaf,
            args.out,
            name=args.name if args.name is not None else default_name,
            wavelengths_nm=args.wavelengths,
            what=args.what,
            bdf_wavelengths_nm=args.bdf_wavelengths,
            bdf_incidence_deg=args.bdf_incidence,
            bdf_patches=args.bdf_patches,
            bdf_rays=args.bdf_rays,
            seed=args.seed,
            threads=args.threads,
        )
    except ValueError as e:
        print(f"phyllo export: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    except (OSError, ImportError) as e:
        print(f"phyllo export: {' '.join(str(e).split())}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("phyllo export: interrupted", file=sys.stderr)
        return 130
    n = len(index["files"]) + 1
    print(f"wrote {n} files to {args.out} (index.json lists them)", file=sys.stderr)
    return 0


__all__ = [
    "WHAT",
    "colorimetry",
    "export",
    "main",
    "parse_grid",
    "read_bdf_npz",
    "read_pbrt_spectrum",
    "spectra_csv",
    "spectra_json",
    "srgb_colour",
    "srgb_colours",
    "write_bdf_npz",
    "write_pbrt_spectrum",
]

if __name__ == "__main__":
    sys.exit(main())
