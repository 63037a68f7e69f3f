"""Colours of spectra: sRGB albedos under CIE D65 (colorimetry by colour-science, an
optional dependency, imported when a colour is computed).

:func:`srgb_colour` is the colour of one reflectance or transmittance spectrum,
:func:`srgb_colours` the front, back and transmission colours of a leaf; the steps
(:func:`xyz`, :func:`linear_srgb`, :func:`encode_srgb`) serve ``phyllo export``'s
colours and the glTF materials of :mod:`phyllo.gltf` alike.
"""

from __future__ import annotations

import functools
import warnings
from typing import TYPE_CHECKING, Any

import numpy as np

from phyllo._errors import bad_input
from phyllo._utils import wavelength_span

if TYPE_CHECKING:
    import numpy.typing as npt

    from phyllo.spectrophotometer import Spectrum

__all__ = [
    "COLOURS",
    "COLOUR_COVERAGE_NM",
    "COLOUR_MAX_GAP_NM",
    "COLOUR_RANGE_NM",
    "ILLUMINANT",
    "OBSERVER",
    "colorimetry",
    "encode_srgb",
    "linear_srgb",
    "srgb_colour",
    "srgb_colours",
    "xyz",
]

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

#: The colours of :func:`srgb_colours`: name -> (side facing the light, quantity).
COLOURS = {
    "front": ("adaxial", "reflectance"),
    "back": ("abaxial", "reflectance"),
    "transmission": ("adaxial", "transmittance"),
}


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
        raise bad_input(
            f"invalid wavelengths_nm: shape {w.shape} (allowed: 1-D, at least two)"
        )
    if v.ndim == 0:
        v = np.full(w.shape, float(v))
    if v.shape != w.shape:
        raise bad_input(
            f"invalid values: shape {v.shape} (allowed: {w.shape}, one per wavelength)"
        )
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(v))):
        raise bad_input("invalid spectrum: not finite (allowed: finite numbers)")
    order = np.argsort(w)
    w, v = w[order], v[order]
    lo, hi = COLOUR_COVERAGE_NM
    # The samples that bracket 400-700 nm and those inside: no gap too wide.
    first = w[w <= lo].max(initial=-np.inf)
    last = w[w >= hi].min(initial=np.inf)
    gaps = np.diff(np.concatenate([[first], w[(w > lo) & (w < hi)], [last]]))
    if np.any(np.diff(w) <= 0) or not np.all(gaps <= COLOUR_MAX_GAP_NM):
        raise bad_input(
            f"invalid wavelengths for colours: {wavelength_span(w)} (allowed: distinct "
            f"wavelengths covering {lo:g}-{hi:g} nm with gaps of at most "
            f"{COLOUR_MAX_GAP_NM:g} nm)"
        )
    tristimulus = xyz(w, v)
    return {
        "xyz": [float(x) for x in tristimulus],
        **encode_srgb(linear_srgb(tristimulus)),
    }


def xyz(wavelengths_nm: npt.ArrayLike, values: npt.ArrayLike) -> np.ndarray:
    """CIE XYZ under D65 of a spectrum (fractions at ``wavelengths_nm`` nm, any
    order, unchecked): interpolated linearly, held constant beyond its ends out to
    360 and 780 nm, integrated every 1 nm against the CIE 1931 2 degree
    colour-matching functions times D65 (``colour.sd_to_XYZ``); Y = 1 for a perfect
    reflecting diffuser. Needs colour-science."""
    w = np.asarray(wavelengths_nm, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    order = np.argsort(w)
    colour = _colour()
    shape, cmfs, d65 = _colorimetry()
    sd = colour.SpectralDistribution(
        v[order],
        w[order],
        interpolator=colour.LinearInterpolator,
        extrapolator=colour.Extrapolator,
        extrapolator_kwargs={"method": "Constant", "left": None, "right": None},
    ).align(shape)
    return np.asarray(colour.sd_to_XYZ(sd, cmfs, d65, method="Integration")) / 100.0


def linear_srgb(xyz: npt.ArrayLike) -> np.ndarray:
    """Linear sRGB of CIE XYZ (``colour.XYZ_to_sRGB``; D65 is sRGB's white, so no
    adaptation), not clipped."""
    return np.asarray(_colour().XYZ_to_sRGB(xyz, apply_cctf_encoding=False))


def encode_srgb(linear: npt.ArrayLike) -> dict[str, Any]:
    """``{"srgb_linear", "srgb", "srgb_8bit", "hex", "clipped"}`` of linear sRGB:
    the values as given, clipped to [0, 1] and gamma-encoded, in 8 bits, as
    ``#rrggbb``, and whether the clipping changed anything."""
    linear = np.asarray(linear, dtype=np.float64)
    clipped = np.clip(linear, 0.0, 1.0)
    encoded = np.asarray(_colour().models.eotf_inverse_sRGB(clipped))
    eight = np.rint(encoded * 255.0).astype(int)
    return {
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
        raise bad_input(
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
