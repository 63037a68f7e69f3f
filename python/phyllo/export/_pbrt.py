"""pbrt-v4 spectrum files and the pbrt-v4 materials that use them."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from phyllo._errors import bad_input
from phyllo._phyllo import __version__
from phyllo._utils import OutputFile

if TYPE_CHECKING:
    import numpy.typing as npt

#: pbrt-v4's visible range (``Lambda_min``, ``Lambda_max``), nm: it samples
#: wavelengths there and reads a spectrum file as 0 outside its first and last
#: samples, so :func:`export` holds the end values out to these wavelengths.
PBRT_RANGE_NM = (360.0, 830.0)


def check_increasing(field: str, w: np.ndarray, allowed: str) -> None:
    step = np.flatnonzero(np.diff(w) <= 0)
    if len(step):
        i = step[0]
        raise bad_input(
            f"invalid {field}: {w[i + 1]:g} nm after {w[i]:g} nm (allowed: {allowed})"
        )


def _float_text(x: float) -> str:
    """``repr`` of a float: the shortest text that reads back to the same double."""
    return repr(float(x))


def pbrt_spectrum_text(
    wavelengths_nm: npt.ArrayLike,
    values: npt.ArrayLike,
    comment: str | None = None,
    extend_to_nm: tuple[float, float] | None = None,
) -> str:
    w = np.asarray(wavelengths_nm, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if w.ndim != 1 or len(w) == 0:
        raise bad_input(
            f"invalid wavelengths_nm: shape {w.shape} (allowed: 1-D, at least one)"
        )
    if v.shape != w.shape:
        raise bad_input(
            f"invalid values: shape {v.shape} (allowed: {w.shape}, one per wavelength)"
        )
    if not (np.all(np.isfinite(w)) and np.all(w > 0)):
        bad = float(w[~(np.isfinite(w) & (w > 0))][0])
        raise bad_input(f"invalid wavelengths_nm: {bad} (allowed: finite numbers > 0)")
    check_increasing("wavelengths_nm", w, "strictly increasing, as pbrt-v4 requires")
    if not np.all(np.isfinite(v)):
        bad = float(v[~np.isfinite(v)][0])
        raise bad_input(f"invalid values: {bad} (allowed: finite numbers)")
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
    out = OutputFile("path", path)
    text = pbrt_spectrum_text(wavelengths_nm, values, comment, extend_to_nm)
    out.write(text.encode("ascii"))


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
                raise bad_input(
                    f"invalid pbrt spectrum file {os.fspath(path)}: line {n}: "
                    f"{token!r} (allowed: numbers)"
                )
            numbers.append(x)
    if not numbers or len(numbers) % 2:
        raise bad_input(
            f"invalid pbrt spectrum file {os.fspath(path)}: {len(numbers)} numbers "
            "(allowed: wavelength-value pairs, at least one)"
        )
    a = np.array(numbers, dtype=np.float64).reshape(-1, 2)
    if np.any(np.diff(a[:, 0]) <= 0):
        raise bad_input(
            f"invalid pbrt spectrum file {os.fspath(path)}: wavelengths not strictly "
            "increasing"
        )
    return a[:, 0].copy(), a[:, 1].copy()


PBRT_SNIPPET = """\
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


def pbrt_snippet(name: str, leaf: Mapping[str, Any]) -> str:
    lo, hi = PBRT_RANGE_NM
    model = leaf.get("model", "?")
    return PBRT_SNIPPET.format(
        model=model, name=name, version=__version__, lo=lo, hi=hi
    )
