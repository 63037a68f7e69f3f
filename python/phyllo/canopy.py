"""Canopy reflectance of phyllo's leaves through 4SAIL.

:func:`sail` measures a leaf's hemispherical reflectance and transmittance with
phyllo's spectrophotometer (the exact estimator by default) on 4SAIL's grid, 400-2500
nm every 1 nm, and hands them to ``prosail.run_sail`` (PyPI ``prosail``, J.
Gomez-Dans' Python 4SAIL: Verhoef et al. 2007, IEEE TGRS 45(6) 1808-1822), which
returns the canopy's reflectance factors. SAIL itself is not re-implemented here.
The result is a :class:`CanopySpectrum`: the factors, and the leaf and soil spectra
exactly as they were handed to 4SAIL.

Parameters of the canopy (``prosail``'s names and units):

==============  ========================================================  =========
name            meaning                                                   default
==============  ========================================================  =========
``lai``         leaf area index, m^2 of leaf per m^2 of ground, >= 0      required
``typelidf``    leaf inclination distribution: 2 Campbell's ellipsoidal   2
                (``lidfa`` its mean leaf angle, degrees in [0, 90]),
                1 Verhoef's bimodal (``lidfa``, ``lidfb`` with
                ``|lidfa| + |lidfb| <= 1``)
``lidfa``       see ``typelidf`` (57: nearly spherical)                   57
``lidfb``       see ``typelidf`` (ignored for 2)                          0
``hspot``       hot-spot parameter: leaf size over canopy height, >= 0    0.01
``tts``         sun zenith angle, degrees in [0, 90)                      30
``tto``         view zenith angle, degrees in [0, 90)                     0
``psi``         relative azimuth of view and sun, degrees in [0, 360]     0
``soil``        ``"dry"`` (prosail's soil spectrum 1: ``rsoil=1,          "dry"
                psoil=1``), ``"wet"`` (its spectrum 2: ``psoil=0``), a
                CSV file of ``wavelength_nm,reflectance`` rows, or an
                array (one value per grid wavelength, or a
                ``(wavelength_nm, reflectance)`` pair)
``factor``      ``"SDR"`` (bidirectional reflectance factor, sun to       "SDR"
                view), ``"BHR"`` (bi-hemispherical), ``"DHR"``
                (directional-hemispherical, sun), ``"HDR"``
                (hemispherical-directional, view), or a list of them
==============  ========================================================  =========

Which face of the leaf
----------------------
4SAIL takes one reflectance and one transmittance per wavelength for every leaf
and both of its faces (bi-Lambertian leaves), while phyllo measures a leaf with
either side toward the light. ``leaf_sides`` picks what 4SAIL gets:

* ``"adaxial"`` (default): the leaf measured with its face (upper side) toward the
  light, as a spectrophotometer measures a leaf. Right for a canopy whose leaves
  present their faces to the sun and the sensor, most crops' during the day.
* ``"abaxial"``: measured with its back toward the light; a canopy of leaves turned
  over (wind, wilting, paraheliotropic leaves folding away from the sun).
* ``"mean"``: the mean of the two sides' R and T, wavelength by wavelength; a
  canopy whose leaves show either face equally often.

The difference between the first two bounds the error of 4SAIL's one-spectrum
assumption for a given leaf.

The grid and leaves that do not cover it
----------------------------------------
4SAIL's equations are wavelength by wavelength, so a canopy spectrum can be had on
any part of its grid. A phyllo leaf is measured on the 1-nm wavelengths inside its
model's own span (``leaf.default_wavelengths_nm()``): 400-2500 nm for ``abmb`` and
``abmu`` (the presets ``soybean-0219`` and ``corn-0141``); 400-700 nm for the 1997
model ``abm97`` (``soybean-1997``), whose leaf absorbs by chlorophyll and carotenoids
only and so is lossless (R + T = 1) beyond about 750 nm, which 4SAIL cannot take
(its four-stream solution divides by zero). Band values of such a canopy exist only
for bands inside 400-700 nm (:mod:`phyllo.bands` refuses the others). A precomputed
``leaf_spectrum`` is interpolated linearly onto the 1-nm wavelengths it covers
(used as it is when it already lies on them); the soil spectrum must cover them.

Bad input raises :class:`ValueError` with one line naming the field, its value and
what is allowed. From the shell: ``python -m phyllo.canopy`` (``phyllo canopy``),
``--help`` for its options.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import re
import secrets
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

import phyllo

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from phyllo.bands import BandValues

#: 4SAIL's grid as prosail defines it: 400-2500 nm every 1 nm (2101 values).
SAIL_GRID_NM = np.arange(400.0, 2501.0)

#: The canopy reflectance factors ``prosail.run_sail`` returns, and what they are.
FACTORS = {
    "SDR": "bidirectional reflectance factor (sun to view; prosail's rsot)",
    "BHR": "bi-hemispherical reflectance (diffuse in, hemisphere out; rddt)",
    "DHR": "directional-hemispherical reflectance (sun in, hemisphere out; rsdt)",
    "HDR": "hemispherical-directional reflectance factor (diffuse in, view; rdot)",
}

#: The order ``prosail.run_sail(..., factor="ALL")`` returns them in.
_ALL_ORDER = ("SDR", "BHR", "DHR", "HDR")

LEAF_SIDES = ("adaxial", "abaxial", "mean")

#: The named soils: prosail's brightness ``rsoil`` and moisture ``psoil``, mixing its
#: dry (spectrum 1) and wet (spectrum 2) soils as ``rsoil * (psoil * s1 + (1 -
#: psoil) * s2)``.
SOILS = {"dry": (1.0, 1.0), "wet": (1.0, 0.0)}


def _prosail() -> Any:
    try:
        import prosail
    except ImportError:
        raise ImportError(
            "phyllo.canopy needs prosail (4SAIL): pip install 'prosail>=2.0.5'"
        ) from None
    return prosail


# --- validation -------------------------------------------------------------------


def _shown(value: Any) -> str:
    """A value as an error message shows it: text as typed, anything else repr."""
    return value.strip() if isinstance(value, str) else repr(value)


def _number(field: str, value: Any, allowed: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if not math.isfinite(x):
        raise ValueError(f"invalid {field}: {_shown(value)} (allowed: {allowed})")
    return x


def _in_range(
    field: str,
    value: Any,
    lo: float,
    hi: float,
    *,
    hi_open: bool = False,
    unit: str = "",
) -> float:
    close = ")" if hi_open else "]"
    if math.isinf(hi):
        allowed = f"a number >= {lo:g}{unit}"
    else:
        allowed = f"{unit.strip() or 'a number'} in [{lo:g}, {hi:g}{close}"
    x = _number(field, value, allowed)
    if x < lo or x > hi or (hi_open and x == hi):
        raise ValueError(f"invalid {field}: {_shown(value)} (allowed: {allowed})")
    return x


def _factors(factor: str | Sequence[str]) -> tuple[str, ...]:
    items = [factor] if isinstance(factor, str) else list(factor)
    try:
        names = [f.strip().upper() for i in items for f in str(i).split(",")]
    except AttributeError:
        names = []
    bad = [f for f in names if f not in FACTORS]
    if bad or not names:
        raise ValueError(
            f"invalid factor: {factor!r} (allowed: one or more of {', '.join(FACTORS)})"
        )
    return tuple(dict.fromkeys(names))


def canopy_parameters(
    *,
    lai: float,
    lidfa: float = 57.0,
    lidfb: float = 0.0,
    typelidf: int = 2,
    hspot: float = 0.01,
    tts: float = 30.0,
    tto: float = 0.0,
    psi: float = 0.0,
) -> dict[str, Any]:
    """The canopy's parameters checked, as floats (``typelidf`` an int);
    ``ValueError`` naming the first bad one."""
    out: dict[str, Any] = {
        "lai": _in_range("lai (leaf area index)", lai, 0.0, math.inf),
    }
    if typelidf not in (1, 2) or isinstance(typelidf, bool):
        raise ValueError(
            f"invalid typelidf: {typelidf!r} (allowed: 1, Verhoef's bimodal, or 2, "
            "Campbell's ellipsoidal)"
        )
    out["typelidf"] = int(typelidf)
    if typelidf == 2:
        out["lidfa"] = _in_range(
            "lidfa (mean leaf angle, typelidf 2)", lidfa, 0.0, 90.0, unit=" degrees"
        )
        out["lidfb"] = _number("lidfb", lidfb, "a number (ignored for typelidf 2)")
    else:
        a = _number("lidfa", lidfa, "a number in [-1, 1]")
        b = _number("lidfb", lidfb, "a number in [-1, 1]")
        if abs(a) + abs(b) > 1.0:
            raise ValueError(
                f"invalid lidfa, lidfb: {_shown(lidfa)}, {_shown(lidfb)} (allowed for "
                "typelidf 1: "
                "|lidfa| + |lidfb| <= 1)"
            )
        out["lidfa"], out["lidfb"] = a, b
    out["hspot"] = _in_range("hspot (hot-spot parameter)", hspot, 0.0, math.inf)
    out["tts"] = _in_range(
        "tts (sun zenith angle)", tts, 0.0, 90.0, hi_open=True, unit=" degrees"
    )
    out["tto"] = _in_range(
        "tto (view zenith angle)", tto, 0.0, 90.0, hi_open=True, unit=" degrees"
    )
    out["psi"] = _in_range("psi (relative azimuth)", psi, 0.0, 360.0, unit=" degrees")
    return out


# --- spectra on the grid ----------------------------------------------------------


def _grid_within(lo: float, hi: float) -> np.ndarray:
    w = SAIL_GRID_NM[(SAIL_GRID_NM >= lo - 1e-9) & (SAIL_GRID_NM <= hi + 1e-9)]
    return w


def _on_grid(
    field: str, wl: np.ndarray, values: np.ndarray, grid: np.ndarray
) -> np.ndarray:
    """``values`` (at ``wl``) at the grid's wavelengths: as they are when ``wl`` is
    the grid, else linearly interpolated."""
    if len(wl) == len(grid) and np.array_equal(wl, grid):
        return np.array(values, dtype=np.float64)
    if grid[0] < wl[0] - 1e-9 or grid[-1] > wl[-1] + 1e-9:
        raise ValueError(
            f"invalid {field}: it covers {wl[0]:g}-{wl[-1]:g} nm (allowed: a spectrum "
            f"covering {grid[0]:g}-{grid[-1]:g} nm)"
        )
    return np.interp(grid, wl, values)


def _spectrum_arrays(field: str, wl: Any, *columns: Any) -> list[np.ndarray]:
    try:
        arrays = [np.asarray(a, dtype=np.float64) for a in (wl, *columns)]
    except (TypeError, ValueError):
        raise ValueError(f"invalid {field}: not numbers (allowed: arrays of numbers)")
    w = arrays[0]
    if w.ndim != 1 or len(w) < 1 or any(a.shape != w.shape for a in arrays):
        shapes = ", ".join(str(a.shape) for a in arrays)
        raise ValueError(
            f"invalid {field}: shapes {shapes} (allowed: 1-D arrays of one length)"
        )
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise ValueError(f"invalid {field}: not finite (allowed: finite numbers)")
    if np.any(np.diff(w) <= 0):
        raise ValueError(
            f"invalid {field}: wavelengths not strictly increasing (allowed: "
            "increasing nm)"
        )
    return arrays


def _check_leaf_values(
    field: str, wl: np.ndarray, r: np.ndarray, t: np.ndarray
) -> None:
    bad = np.flatnonzero((r < 0) | (t < 0) | (r + t >= 1.0))
    if len(bad):
        i = bad[0]
        raise ValueError(
            f"invalid {field}: R = {r[i]:g}, T = {t[i]:g} at {wl[i]:g} nm (allowed: "
            "R, T >= 0 and R + T < 1: 4SAIL cannot take a lossless leaf)"
        )


def read_soil_csv(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """A soil spectrum from a CSV file: rows ``wavelength_nm,reflectance`` (commas,
    semicolons, tabs or spaces between them; a header line and ``#`` comments are
    skipped), wavelengths in nm strictly increasing, reflectances in [0, 1].

    ``ValueError`` (one line) if the file cannot be read or is not such a spectrum.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        why = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
        raise ValueError(f"invalid soil file {p}: cannot read it ({why})") from None
    rows = []
    for n, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        cells = [c for c in re.split(r"[,;\t ]+", line) if c]
        try:
            numbers = [float(c) for c in cells]
        except ValueError:
            if not rows and n == _first_line(text):
                continue  # a header
            raise ValueError(
                f"invalid soil file {p}: line {n}: {line[:40]!r} (allowed: "
                "wavelength_nm,reflectance rows of numbers)"
            ) from None
        if len(numbers) != 2:
            raise ValueError(
                f"invalid soil file {p}: line {n} has {len(numbers)} values (allowed: "
                "two, wavelength_nm,reflectance)"
            )
        rows.append(numbers)
    if len(rows) < 2:
        raise ValueError(
            f"invalid soil file {p}: {len(rows)} rows of numbers (allowed: a spectrum "
            "of wavelength_nm,reflectance rows, at least two)"
        )
    a = np.array(rows)
    w, s = _spectrum_arrays(f"soil file {p}", a[:, 0], a[:, 1])
    if np.any((s < 0) | (s > 1)):
        raise ValueError(
            f"invalid soil file {p}: reflectance {s[(s < 0) | (s > 1)][0]:g} (allowed: "
            "fractions in [0, 1])"
        )
    return w, s


def _first_line(text: str) -> int:
    for n, line in enumerate(text.splitlines(), start=1):
        if line.split("#", 1)[0].strip():
            return n
    return 0


def soil_spectrum(
    soil: str | os.PathLike[str] | Any, grid: np.ndarray
) -> tuple[np.ndarray, dict[str, Any]]:
    """The soil reflectance on ``grid`` (nm, a part of :data:`SAIL_GRID_NM`) and
    its description for the canopy parameters."""
    if isinstance(soil, str) and soil.strip().lower() in SOILS:
        name = soil.strip().lower()
        rsoil, psoil = SOILS[name]
        lib = _prosail().spectral_lib.soil
        # prosail's own mixture, on its whole grid (the same floating-point
        # operations as run_sail's), then the grid's part of it.
        full = rsoil * (psoil * lib.rsoil1 + (1.0 - psoil) * lib.rsoil2)
        index = np.rint(grid - SAIL_GRID_NM[0]).astype(int)
        return np.asarray(full, dtype=np.float64)[index], {
            "soil": name,
            "rsoil": rsoil,
            "psoil": psoil,
        }
    if isinstance(soil, (str, os.PathLike)):
        w, s = read_soil_csv(soil)
        return _on_grid(f"soil file {os.fspath(soil)}", w, s, grid), {
            "soil": os.fspath(soil)
        }
    try:
        a = np.asarray(soil, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"invalid soil: {type(soil).__name__} (allowed: 'dry', 'wet', a CSV file, "
            "or an array)"
        ) from None
    if a.ndim == 1 and len(a) == len(grid):
        (s,) = _spectrum_arrays("soil", grid, a)[1:]
    elif a.ndim == 2 and 2 in a.shape:
        pair = a if a.shape[0] == 2 else a.T
        w, s = _spectrum_arrays("soil", pair[0], pair[1])
        s = _on_grid("soil", w, s, grid)
    else:
        raise ValueError(
            f"invalid soil: an array of shape {a.shape} (allowed: {len(grid)} values, "
            f"one per nm of {grid[0]:g}-{grid[-1]:g} nm, or a (wavelength_nm, "
            "reflectance) pair)"
        )
    if np.any((s < 0) | (s > 1)):
        raise ValueError(
            f"invalid soil: reflectance {s[(s < 0) | (s > 1)][0]:g} (allowed: "
            "fractions in [0, 1])"
        )
    return s, {"soil": "array"}


def _leaf_on_grid(
    leaf: Any,
    leaf_spectrum: Any,
    leaf_sides: str | None,
    estimator: str | None,
    spectrum_options: Mapping[str, Any],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Any], dict[str, Any] | None]:
    """(grid, R, T, leaf description, instrument) of the leaf handed to 4SAIL."""
    if (leaf is None) == (leaf_spectrum is None):
        raise ValueError(
            "invalid leaf: give exactly one of leaf (a phyllo.Leaf or Spectrum) and "
            "leaf_spectrum (wavelength_nm, reflectance, transmittance)"
        )
    if leaf_spectrum is not None:
        if leaf_sides is not None:
            raise ValueError(
                f"invalid leaf_sides: {leaf_sides!r} (allowed: only with a phyllo "
                "leaf or Spectrum; leaf_spectrum is one R and T)"
            )
        try:
            wl, r, t = leaf_spectrum
        except (TypeError, ValueError):
            raise ValueError(
                "invalid leaf_spectrum: not three arrays (allowed: (wavelength_nm, "
                "reflectance, transmittance))"
            ) from None
        wl, r, t = _spectrum_arrays("leaf_spectrum", wl, r, t)
        grid = _grid_within(wl[0], wl[-1])
        if len(grid) == 0:
            raise ValueError(
                f"invalid leaf_spectrum: it covers {wl[0]:g}-{wl[-1]:g} nm (allowed: "
                "a spectrum covering at least one nm of 4SAIL's 400-2500 nm)"
            )
        r = _on_grid("leaf_spectrum", wl, r, grid)
        t = _on_grid("leaf_spectrum", wl, t, grid)
        return grid, r, t, {"source": "leaf_spectrum given by the caller"}, None
    sides_choice = "adaxial" if leaf_sides is None else leaf_sides
    if sides_choice not in LEAF_SIDES:
        raise ValueError(
            f"invalid leaf_sides: {leaf_sides!r} (allowed: {', '.join(LEAF_SIDES)})"
        )
    sides = ("adaxial", "abaxial") if sides_choice == "mean" else (sides_choice,)
    if isinstance(leaf, phyllo.Leaf):
        span = leaf.default_wavelengths_nm()
        grid = _grid_within(float(np.min(span)), float(np.max(span)))
        spec = phyllo.spectrum(
            leaf,
            side="both" if len(sides) == 2 else sides[0],
            wavelengths_nm=grid,
            estimator=estimator,
            **spectrum_options,
        )
    elif hasattr(leaf, "sides") and hasattr(leaf, "instrument"):
        spec = leaf
        missing = [s for s in sides if s not in spec.sides]
        if missing:
            raise ValueError(
                f"invalid leaf: the spectrum has no {' or '.join(missing)} side "
                f"(allowed for leaf_sides={sides_choice!r}: a spectrum with "
                f"{' and '.join(sides)})"
            )
        wl = spec[sides[0]].wavelength_nm
        if len(wl) < 1 or not np.all(np.diff(wl) > 0):
            raise ValueError(
                "invalid leaf: the spectrum's wavelengths are not increasing"
            )
        grid = _grid_within(wl[0], wl[-1])
        if len(grid) == 0:
            raise ValueError(
                f"invalid leaf: the spectrum covers {wl[0]:g}-{wl[-1]:g} nm (allowed: "
                "at least one nm of 4SAIL's 400-2500 nm)"
            )
    else:
        raise ValueError(
            f"invalid leaf: {type(leaf).__name__} (allowed: a phyllo.Leaf or a "
            "phyllo.Spectrum)"
        )
    rs, ts = [], []
    for side in sides:
        s = spec[side]
        rs.append(_on_grid(f"{side} spectrum", s.wavelength_nm, s.reflectance, grid))
        ts.append(_on_grid(f"{side} spectrum", s.wavelength_nm, s.transmittance, grid))
    if len(sides) == 2:
        r, t = 0.5 * (rs[0] + rs[1]), 0.5 * (ts[0] + ts[1])
    else:
        r, t = rs[0], ts[0]
    return grid, r, t, dict(spec.leaf), dict(spec.instrument)


# --- the result -------------------------------------------------------------------


def _frozen(a: Any) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.flags.writeable = False
    return a


class CanopySpectrum:
    """A canopy's reflectance factors from 4SAIL, and what 4SAIL was given.

    ``wavelength_nm`` (nm), ``factors`` (name -> array, in the order asked for;
    also ``result["SDR"]``), ``leaf_reflectance`` and ``leaf_transmittance`` (the
    leaf spectrum exactly as handed to 4SAIL), ``soil_reflectance`` (likewise),
    ``leaf`` (the leaf's parameters), ``instrument`` (how the leaf was measured;
    ``None`` for a given ``leaf_spectrum``), ``parameters`` (the canopy's), and
    ``seconds`` (the time of the call). Arrays are read-only float64.
    """

    def __init__(
        self,
        wavelength_nm: Any,
        factors: Mapping[str, Any],
        leaf_reflectance: Any,
        leaf_transmittance: Any,
        soil_reflectance: Any,
        leaf: Mapping[str, Any],
        instrument: Mapping[str, Any] | None,
        parameters: Mapping[str, Any],
        label: str = "leaf",
        seconds: float = math.nan,
    ) -> None:
        self.wavelength_nm = _frozen(wavelength_nm)
        self.factors = {k: _frozen(v) for k, v in factors.items()}
        self.leaf_reflectance = _frozen(leaf_reflectance)
        self.leaf_transmittance = _frozen(leaf_transmittance)
        self.soil_reflectance = _frozen(soil_reflectance)
        self.leaf = dict(leaf)
        self.instrument = None if instrument is None else dict(instrument)
        self.parameters = dict(parameters)
        self.label = label
        self.seconds = seconds

    def __getitem__(self, factor: str) -> np.ndarray:
        try:
            return self.factors[factor.upper()]
        except KeyError:
            raise KeyError(
                f"no {factor!r} factor in this result (computed: {', '.join(self.factors)})"
            ) from None

    def __repr__(self) -> str:
        w = self.wavelength_nm
        return (
            f"<CanopySpectrum {', '.join(self.factors)} of {self.label}: LAI "
            f"{self.parameters.get('lai')}, {len(w)} wavelengths, {w[0]:g}-{w[-1]:g} nm>"
        )

    def bands(self, sensor: str | Any = "sentinel2a", **kwargs: Any) -> BandValues:
        """The factors' band values for ``sensor`` (:func:`phyllo.bands.bands`)."""
        from phyllo.bands import bands

        return bands(self, sensor, **kwargs)

    def to_json(self, bands: BandValues | None = None) -> dict[str, Any]:
        """``{"leaf", "instrument", "canopy_parameters", "leaf_spectrum": {
        "wavelength_nm", "reflectance", "transmittance"}, "soil_spectrum": {
        "wavelength_nm", "reflectance"}, "canopy": {"wavelength_nm", <factor>: [...]},
        "bands": {...}}`` (``bands`` only when given: ``BandValues.to_json()``)."""
        w = self.wavelength_nm.tolist()
        out: dict[str, Any] = {
            "leaf": self.leaf,
            "instrument": self.instrument,
            "canopy_parameters": self.parameters,
            "leaf_spectrum": {
                "wavelength_nm": w,
                "reflectance": self.leaf_reflectance.tolist(),
                "transmittance": self.leaf_transmittance.tolist(),
            },
            "soil_spectrum": {
                "wavelength_nm": w,
                "reflectance": self.soil_reflectance.tolist(),
            },
            "canopy": {
                "wavelength_nm": w,
                **{k: v.tolist() for k, v in self.factors.items()},
            },
        }
        if bands is not None:
            out["bands"] = bands.to_json()
        return out

    def to_csv(self, path: str | os.PathLike[str] | None = None) -> str:
        """Columns ``wavelength_nm, <factor>..., leaf_reflectance,
        leaf_transmittance, soil_reflectance``, one row per wavelength, numbers at
        full precision. Returns the text; with ``path`` also writes it atomically."""
        cols = {
            "wavelength_nm": self.wavelength_nm,
            **self.factors,
            "leaf_reflectance": self.leaf_reflectance,
            "leaf_transmittance": self.leaf_transmittance,
            "soil_reflectance": self.soil_reflectance,
        }
        lines = [",".join(cols)]
        for row in zip(*cols.values()):
            lines.append(",".join(map(_format, row)))
        text = "\n".join(lines) + "\n"
        if path is not None:
            _write_atomic(path, text.encode())
        return text

    def plot(
        self,
        path: str | os.PathLike[str] | None = None,
        bands: BandValues | None = None,
    ) -> Figure:
        """The canopy's factor(s) against wavelength, with the leaf's R and T and
        the soil handed to 4SAIL (thin lines) and, with ``bands``, each band's value
        as a bar across its full width at half maximum. With ``path``, saved there
        (PNG, or the suffix's format) atomically and off-screen. Needs matplotlib."""
        return plot_canopy(self, path=path, bands=bands)


def _format(x: float) -> str:
    x = float(x)
    if math.isnan(x):
        return "NaN"
    return np.format_float_positional(x, unique=True, trim="-")


def _write_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same directory and
    a rename, so that a failure never leaves a partial file."""
    path = os.fspath(path)
    directory, name = os.path.split(path)
    tmp = os.path.join(directory, f".{name}.{secrets.token_hex(4)}.tmp")
    try:
        with open(tmp, "xb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def plot_canopy(
    canopy: CanopySpectrum,
    path: str | os.PathLike[str] | None = None,
    bands: BandValues | None = None,
) -> Figure:
    """See :meth:`CanopySpectrum.plot`."""
    fig = _canopy_figure(canopy, bands, offscreen=path is not None)
    if path is not None:
        _write_atomic(path, _figure_bytes(fig, path))
    return fig


def _figure_bytes(fig: Figure, path: str | os.PathLike[str]) -> bytes:
    """The figure in the format of ``path``'s suffix (PNG by default), 150 dpi."""
    buf = io.BytesIO()
    suffix = os.path.splitext(os.fspath(path))[1].lstrip(".").lower() or "png"
    fig.savefig(buf, format=suffix, dpi=150)
    return buf.getvalue()


def _canopy_figure(
    canopy: CanopySpectrum, bands: BandValues | None, offscreen: bool
) -> Figure:
    """Draw :meth:`CanopySpectrum.plot`'s figure: off-screen (Agg, leaving
    pyplot's state alone) or through pyplot."""
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise ImportError("plotting needs matplotlib: pip install matplotlib") from None
    if offscreen:
        fig = Figure(figsize=(10.0, 5.0), layout="constrained")
    else:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=(10.0, 5.0), layout="constrained")
    ax = fig.subplots()
    w = canopy.wavelength_nm
    colours = {"SDR": "C0", "BHR": "C1", "DHR": "C2", "HDR": "C4"}
    for name, v in canopy.factors.items():
        ax.plot(w, v, color=colours.get(name), lw=1.6, label=f"canopy {name}")
    ax.plot(w, canopy.leaf_reflectance, color="0.45", lw=0.8, ls="--", label="leaf R")
    ax.plot(w, canopy.leaf_transmittance, color="0.45", lw=0.8, ls=":", label="leaf T")
    ax.plot(w, canopy.soil_reflectance, color="#8c564b", lw=0.8, label="soil")
    if bands is not None:
        for name, values in bands.values.items():
            colour = colours.get(name, "k")
            for i, band in enumerate(bands.names):
                c, half = bands.centre_nm[i], 0.5 * bands.fwhm_nm[i]
                ax.plot(
                    [c - half, c + half],
                    [values[i]] * 2,
                    color=colour,
                    lw=4.0,
                    alpha=0.55,
                    solid_capstyle="butt",
                )
                ax.plot([c], [values[i]], "o", color=colour, ms=3.5)
                ax.annotate(
                    band,
                    (c, values[i]),
                    textcoords="offset points",
                    xytext=(0, 5),
                    ha="center",
                    fontsize=7,
                )
        ax.plot(
            [],
            [],
            color=colours.get(next(iter(bands.values)), "k"),
            lw=4.0,
            alpha=0.55,
            label=f"{bands.sensor} bands (bar: FWHM)",
        )
    p = canopy.parameters
    ax.set_title(
        f"4SAIL canopy of {canopy.label} leaves ({p.get('leaf_sides') or 'given'} "
        f"spectrum): LAI {p['lai']:g}, mean leaf angle {p['lidfa']:g} deg, "
        f"sun {p['sun_zenith_deg']:g} deg, view {p['view_zenith_deg']:g} deg, "
        f"{p['soil']} soil",
        fontsize="small",
        loc="left",
    )
    ax.set_xlabel("wavelength (nm)")
    ax.set_ylabel("reflectance factor / leaf fraction")
    ax.set_xlim(w[0], w[-1])
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    fig.legend(loc="outside lower center", ncols=5, fontsize="small", frameon=False)
    return fig


# --- 4SAIL ------------------------------------------------------------------------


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
    factors = _factors(factor)
    grid, r, t, leaf_dict, instrument = _leaf_on_grid(
        leaf, leaf_spectrum, leaf_sides, estimator, spectrum_options
    )
    _check_leaf_values("leaf spectrum", grid, r, t)
    soil_r, soil_info = soil_spectrum(soil, grid)
    prosail = _prosail()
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
    by_name = dict(zip(_ALL_ORDER, result))
    out = {}
    for name in factors:
        v = np.broadcast_to(np.asarray(by_name[name], dtype=np.float64), grid.shape)
        if not np.all(np.isfinite(v)):
            bad = grid[~np.isfinite(v)][0]
            raise ValueError(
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


# --- the command line -------------------------------------------------------------


#: The command line's names of :func:`sail`'s parameters, for its error messages.
_OPTIONS = {
    "lai": "--lai",
    "lidfa, lidfb": "--lidfa, --lidfb",
    "lidfa": "--lidfa",
    "lidfb": "--lidfb",
    "typelidf": "--typelidf",
    "hspot": "--hspot",
    "tts": "--sun-zenith",
    "tto": "--view-zenith",
    "psi": "--relative-azimuth",
    "factor": "--factor",
    "leaf_sides": "--leaf-sides",
    "soil": "--soil",
    "sensor": "--bands",
    "bands": "--band-names",
}


def _cli_message(message: str) -> str:
    """``message`` in one line, with the parameter it names as the option."""
    message = " ".join(message.split())
    m = re.match(r"invalid ([a-z_]+(?:, [a-z_]+)?)\b", message)
    if m and m.group(1) in _OPTIONS:
        message = f"invalid {_OPTIONS[m.group(1)]}{message[m.end() :]}"
    return message


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad input in one line (exit 2), like the Rust CLI."""

    def error(self, message: str) -> Any:
        message = re.sub(r"^argument [^:]+: ", "", message)
        self.exit(2, f"phyllo canopy: {' '.join(message.split())}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="phyllo canopy",
        description=(
            "Canopy reflectance of a phyllo leaf through 4SAIL (prosail.run_sail): "
            "the leaf's hemispherical R and T (exact estimator) on 4SAIL's 400-2500 "
            "nm grid every 1 nm (400-700 nm for abm97 leaves), the canopy's "
            "reflectance factor(s), and optionally a sensor's band values."
        ),
        epilog=(
            "Output: CSV (one row per wavelength: wavelength_nm, the factors, "
            "leaf_reflectance, leaf_transmittance, soil_reflectance; with --bands one "
            "row per band instead) or JSON (leaf, instrument, canopy_parameters, "
            "leaf_spectrum as handed to 4SAIL, soil_spectrum, canopy, bands) on "
            "stdout or to --out. Files are written atomically, only after every "
            "computation succeeded. Bad input: one line on stderr, exit code 2, no "
            "file written."
        ),
    )
    leaf = p.add_mutually_exclusive_group(required=True)
    leaf.add_argument("--preset", metavar="NAME", help="a preset leaf (phyllo presets)")
    leaf.add_argument(
        "--leaf",
        metavar="FILE",
        help="a leaf file: TOML with a `model` key, or a reference ABM-B/ABM-U JSON "
        "sample file with --model",
    )
    p.add_argument(
        "--model",
        choices=("abmb", "abmu"),
        help="the model of a JSON sample file given with --leaf",
    )
    p.add_argument(
        "--lai", required=True, metavar="LAI", help="leaf area index, m^2/m^2, >= 0"
    )
    p.add_argument(
        "--lidfa",
        default="57",
        metavar="A",
        help="leaf angle distribution parameter a: with --typelidf 2 the mean leaf "
        "angle in degrees [0, 90] (default 57, nearly spherical)",
    )
    p.add_argument(
        "--lidfb",
        default="0",
        metavar="B",
        help="parameter b of --typelidf 1 (Verhoef's bimodal; |a| + |b| <= 1; "
        "default 0)",
    )
    p.add_argument(
        "--typelidf",
        default="2",
        choices=("1", "2"),
        help="leaf angle distribution: 2 Campbell's ellipsoidal (default), 1 "
        "Verhoef's bimodal",
    )
    p.add_argument(
        "--hspot",
        default="0.01",
        metavar="H",
        help="hot-spot parameter, leaf size / canopy height, >= 0 (default 0.01)",
    )
    p.add_argument(
        "--sun-zenith",
        default="30",
        metavar="DEG",
        help="sun zenith angle, degrees in [0, 90) (default 30)",
    )
    p.add_argument(
        "--view-zenith",
        default="0",
        metavar="DEG",
        help="view zenith angle, degrees in [0, 90) (default 0)",
    )
    p.add_argument(
        "--relative-azimuth",
        default="0",
        metavar="DEG",
        help="relative azimuth of view and sun, degrees in [0, 360] (default 0)",
    )
    p.add_argument(
        "--soil",
        default="dry",
        metavar="dry|wet|FILE",
        help="soil: dry (prosail's spectrum 1, rsoil=1 psoil=1; default), wet (its "
        "spectrum 2, psoil=0), or a CSV file of wavelength_nm,reflectance rows",
    )
    p.add_argument(
        "--factor",
        default="SDR",
        metavar="LIST",
        help="reflectance factor(s), comma-separated: SDR (bidirectional; default), "
        "BHR, DHR, HDR",
    )
    p.add_argument(
        "--leaf-sides",
        default="adaxial",
        choices=LEAF_SIDES,
        help="the leaf measurement 4SAIL gets for both faces: adaxial (face toward "
        "the light; default), abaxial, or the mean of the two",
    )
    p.add_argument(
        "--bands",
        metavar="SENSOR",
        help="band values for a sensor: sentinel2a, sentinel2b, landsat8, landsat9, "
        "modis, modis-aqua",
    )
    p.add_argument(
        "--band-names",
        metavar="LIST",
        help="only these bands of --bands, comma-separated (e.g. B2,B3,B4 for a leaf "
        "covering 400-700 nm)",
    )
    p.add_argument("--format", choices=("csv", "json"), default="csv")
    p.add_argument("--out", metavar="FILE", help="output file (default stdout)")
    p.add_argument("--plot", metavar="FILE.png", help="also draw the spectrum there")
    return p


def _load_leaf(args: argparse.Namespace) -> tuple[phyllo.Leaf, str]:
    if args.preset is not None:
        if args.model is not None:
            raise ValueError(
                "invalid --model: it applies only to a reference JSON sample file "
                "given with --leaf (a preset has its model)"
            )
        return phyllo.Leaf.preset(args.preset), args.preset
    path = Path(args.leaf)
    try:
        leaf = phyllo.Leaf.from_file(path, model=args.model)
    except OSError as e:
        raise ValueError(f"cannot read leaf file {path}: {e.strerror or e}") from None
    return leaf, path.stem


def _check_writable(field: str, path: str | None) -> None:
    if path is None:
        return
    parent = Path(path).absolute().parent
    if not parent.is_dir():
        raise ValueError(
            f"invalid {field}: {path} (its directory {parent} does not exist)"
        )
    if Path(path).is_dir():
        raise ValueError(f"invalid {field}: {path} is a directory (allowed: a file)")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m phyllo.canopy ARGS`` (``phyllo canopy ARGS``); returns the exit
    status: 0, 2 for bad input (one line on stderr, nothing written), 1 if writing
    failed."""
    args = _parser().parse_args(argv)
    try:
        _check_writable("--out", args.out)
        _check_writable("--plot", args.plot)
        leaf, name = _load_leaf(args)
        canopy = sail(
            leaf,
            lai=args.lai,
            lidfa=args.lidfa,
            lidfb=args.lidfb,
            typelidf=int(args.typelidf),
            hspot=args.hspot,
            tts=args.sun_zenith,
            tto=args.view_zenith,
            psi=args.relative_azimuth,
            soil=args.soil,
            factor=args.factor,
            leaf_sides=args.leaf_sides,
            label=name,
        )
        if args.band_names is not None and args.bands is None:
            raise ValueError("invalid --band-names: it needs --bands SENSOR")
        bands = None
        if args.bands is not None:
            bands = canopy.bands(args.bands, names=args.band_names)
        if args.format == "json":
            text = json.dumps(canopy.to_json(bands), indent=1) + "\n"
        elif bands is not None:
            text = bands.to_csv()
        else:
            text = canopy.to_csv()
        png = None
        if args.plot is not None:
            fig = _canopy_figure(canopy, bands, offscreen=True)
            png = _figure_bytes(fig, args.plot)
    except ValueError as e:
        print(f"phyllo canopy: {_cli_message(str(e))}", file=sys.stderr)
        return 2
    except ImportError as e:
        print(f"phyllo canopy: {' '.join(str(e).split())}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("phyllo canopy: interrupted", file=sys.stderr)
        return 130
    try:
        written = []
        if args.out is not None:
            _write_atomic(args.out, text.encode())
            written.append(args.out)
        else:
            sys.stdout.write(text)
        if png is not None:
            _write_atomic(args.plot, png)
            written.append(args.plot)
    except OSError as e:
        print(f"phyllo canopy: cannot write: {e}", file=sys.stderr)
        return 1
    if written:
        print(f"wrote {', '.join(written)}", file=sys.stderr)
    return 0


__all__ = [
    "FACTORS",
    "LEAF_SIDES",
    "SAIL_GRID_NM",
    "SOILS",
    "CanopySpectrum",
    "canopy_parameters",
    "main",
    "plot_canopy",
    "read_soil_csv",
    "sail",
    "soil_spectrum",
]

if __name__ == "__main__":
    sys.exit(main())
