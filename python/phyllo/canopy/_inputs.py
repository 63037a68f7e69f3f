"""The canopy's inputs checked: its parameters, and the leaf and soil spectra on
4SAIL's grid."""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from phyllo._errors import bad_input
from phyllo._phyllo import Leaf
from phyllo.spectrophotometer import spectrum as measure_spectrum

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
ALL_ORDER = ("SDR", "BHR", "DHR", "HDR")

LEAF_SIDES = ("adaxial", "abaxial", "mean")

#: The named soils: prosail's brightness ``rsoil`` and moisture ``psoil``, mixing its
#: dry (spectrum 1) and wet (spectrum 2) soils as ``rsoil * (psoil * s1 + (1 -
#: psoil) * s2)``.
SOILS = {"dry": (1.0, 1.0), "wet": (1.0, 0.0)}


def prosail_module() -> Any:
    try:
        import prosail
    except ImportError:
        raise ImportError(
            "phyllo.canopy needs prosail (4SAIL): pip install 'prosail>=2.0.5'"
        ) from None
    return prosail


def _shown(value: Any) -> str:
    """A value as an error message shows it: text as typed, anything else repr, cut
    to 80 characters."""
    text = value.strip() if isinstance(value, str) else repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _number(field: str, value: Any, allowed: str) -> float:
    # A number (or the command line's text of one), not a flag or a complex number
    # that happens to convert: True is not an LAI of 1.
    if isinstance(value, (bool, np.bool_, bytes, complex)):
        raise bad_input(f"invalid {field}: {_shown(value)} (allowed: {allowed})")
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        x = math.nan
    if not math.isfinite(x):
        raise bad_input(f"invalid {field}: {_shown(value)} (allowed: {allowed})")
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
        raise bad_input(f"invalid {field}: {_shown(value)} (allowed: {allowed})")
    return x


def check_factors(factor: str | Sequence[str]) -> tuple[str, ...]:
    items = [factor] if isinstance(factor, str) else list(factor)
    try:
        names = [f.strip().upper() for i in items for f in str(i).split(",")]
    except AttributeError:
        names = []
    bad = [f for f in names if f not in FACTORS]
    if bad or not names:
        raise bad_input(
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
        raise bad_input(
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
            raise bad_input(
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
        raise bad_input(
            f"invalid {field}: it covers {wl[0]:g}-{wl[-1]:g} nm (allowed: a spectrum "
            f"covering {grid[0]:g}-{grid[-1]:g} nm)"
        )
    return np.interp(grid, wl, values)


def _spectrum_arrays(field: str, wl: Any, *columns: Any) -> list[np.ndarray]:
    try:
        arrays = [np.asarray(a, dtype=np.float64) for a in (wl, *columns)]
    except (TypeError, ValueError):
        raise bad_input(f"invalid {field}: not numbers (allowed: arrays of numbers)")
    w = arrays[0]
    if w.ndim != 1 or len(w) < 1 or any(a.shape != w.shape for a in arrays):
        shapes = ", ".join(str(a.shape) for a in arrays)
        raise bad_input(
            f"invalid {field}: shapes {shapes} (allowed: 1-D arrays of one length)"
        )
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise bad_input(f"invalid {field}: not finite (allowed: finite numbers)")
    if np.any(np.diff(w) <= 0):
        raise bad_input(
            f"invalid {field}: wavelengths not strictly increasing (allowed: "
            "increasing nm)"
        )
    return arrays


def check_leaf_values(field: str, wl: np.ndarray, r: np.ndarray, t: np.ndarray) -> None:
    bad = np.flatnonzero((r < 0) | (t < 0) | (r + t >= 1.0))
    if len(bad):
        i = bad[0]
        raise bad_input(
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
        raise bad_input(f"invalid soil file {p}: cannot read it ({why})") from None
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
            raise bad_input(
                f"invalid soil file {p}: line {n}: {line[:40]!r} (allowed: "
                "wavelength_nm,reflectance rows of numbers)"
            ) from None
        if len(numbers) != 2:
            raise bad_input(
                f"invalid soil file {p}: line {n} has {len(numbers)} values (allowed: "
                "two, wavelength_nm,reflectance)"
            )
        rows.append(numbers)
    if len(rows) < 2:
        raise bad_input(
            f"invalid soil file {p}: {len(rows)} rows of numbers (allowed: a spectrum "
            "of wavelength_nm,reflectance rows, at least two)"
        )
    a = np.array(rows)
    w, s = _spectrum_arrays(f"soil file {p}", a[:, 0], a[:, 1])
    if np.any((s < 0) | (s > 1)):
        raise bad_input(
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
        lib = prosail_module().spectral_lib.soil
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
        raise bad_input(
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
        raise bad_input(
            f"invalid soil: an array of shape {a.shape} (allowed: {len(grid)} values, "
            f"one per nm of {grid[0]:g}-{grid[-1]:g} nm, or a (wavelength_nm, "
            "reflectance) pair)"
        )
    if np.any((s < 0) | (s > 1)):
        raise bad_input(
            f"invalid soil: reflectance {s[(s < 0) | (s > 1)][0]:g} (allowed: "
            "fractions in [0, 1])"
        )
    return s, {"soil": "array"}


def leaf_on_grid(
    leaf: Any,
    leaf_spectrum: Any,
    leaf_sides: str | None,
    estimator: str | None,
    spectrum_options: Mapping[str, Any],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Any], dict[str, Any] | None]:
    """(grid, R, T, leaf description, instrument) of the leaf handed to 4SAIL."""
    if (leaf is None) == (leaf_spectrum is None):
        raise bad_input(
            "invalid leaf: give exactly one of leaf (a phyllo.Leaf or Spectrum) and "
            "leaf_spectrum (wavelength_nm, reflectance, transmittance)"
        )
    if leaf_spectrum is not None:
        if leaf_sides is not None:
            raise bad_input(
                f"invalid leaf_sides: {leaf_sides!r} (allowed: only with a phyllo "
                "leaf or Spectrum; leaf_spectrum is one R and T)"
            )
        try:
            wl, r, t = leaf_spectrum
        except (TypeError, ValueError):
            raise bad_input(
                "invalid leaf_spectrum: not three arrays (allowed: (wavelength_nm, "
                "reflectance, transmittance))"
            ) from None
        wl, r, t = _spectrum_arrays("leaf_spectrum", wl, r, t)
        grid = _grid_within(wl[0], wl[-1])
        if len(grid) == 0:
            raise bad_input(
                f"invalid leaf_spectrum: it covers {wl[0]:g}-{wl[-1]:g} nm (allowed: "
                "a spectrum covering at least one nm of 4SAIL's 400-2500 nm)"
            )
        r = _on_grid("leaf_spectrum", wl, r, grid)
        t = _on_grid("leaf_spectrum", wl, t, grid)
        return grid, r, t, {"source": "leaf_spectrum given by the caller"}, None
    sides_choice = "adaxial" if leaf_sides is None else leaf_sides
    if sides_choice not in LEAF_SIDES:
        raise bad_input(
            f"invalid leaf_sides: {leaf_sides!r} (allowed: {', '.join(LEAF_SIDES)})"
        )
    sides = ("adaxial", "abaxial") if sides_choice == "mean" else (sides_choice,)
    if isinstance(leaf, Leaf):
        span = leaf.default_wavelengths_nm()
        grid = _grid_within(float(np.min(span)), float(np.max(span)))
        spec = measure_spectrum(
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
            raise bad_input(
                f"invalid leaf: the spectrum has no {' or '.join(missing)} side "
                f"(allowed for leaf_sides={sides_choice!r}: a spectrum with "
                f"{' and '.join(sides)})"
            )
        wl = spec[sides[0]].wavelength_nm
        if len(wl) < 1 or not np.all(np.diff(wl) > 0):
            raise bad_input(
                "invalid leaf: the spectrum's wavelengths are not increasing"
            )
        grid = _grid_within(wl[0], wl[-1])
        if len(grid) == 0:
            raise bad_input(
                f"invalid leaf: the spectrum covers {wl[0]:g}-{wl[-1]:g} nm (allowed: "
                "at least one nm of 4SAIL's 400-2500 nm)"
            )
    else:
        raise bad_input(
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
