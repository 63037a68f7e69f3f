"""Measured leaf spectra: a reader of reflectance and transmittance tables, and the
LOPEX93 spectra that phyllo ships.

A measured spectrum is a table with a ``wavelength_nm`` column and a
``reflectance`` and/or ``transmittance`` column (fractions), optionally a ``weight``
column (relative weights per wavelength, >= 0); ``#`` lines are comments, as in the
shipped files. The reader forgives the usual exports: names in any case, quoted,
with aliases (``wavelength``, ``wl``, ``lambda``, ``R``, ``T``, ...), comma,
semicolon, tab or whitespace delimiters, other names mapped with ``columns=``, and
percent with ``percent=True`` (:func:`parse_measured`).
:func:`read_measured` reads such a CSV file, :func:`measured_spectrum`
builds one from arrays, and :func:`lopex` returns a shipped LOPEX93 spectrum
(JRC Ispra, Hosgood et al. 1995: adaxial side toward the light at 8 degrees in an
integrating sphere, 400-2500 nm at 1 nm; provenance in
``crates/phyllo-core/data/README.md``). Every check raises a one-line
``ValueError`` naming the field, the value and what is allowed.

>>> from phyllo.measured import lopex
>>> m = lopex("soybean")
>>> m.wavelength_nm[:2], m.reflectance is not None
(array([400., 401.]), True)
"""

from __future__ import annotations

import functools
import importlib.resources
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from phyllo import _measured_table as _table
from phyllo._errors import bad_input
from phyllo._measured_table import (
    COLUMN_ALIASES,
    COLUMN_KEYS,
    CSV_COLUMNS,
    PERCENT_THRESHOLD,
    SIDES,
    check_faces,
    cli_message,
    column_mapping,
)
from phyllo._utils import frozen

__all__ = [
    "COLUMN_ALIASES",
    "COLUMN_KEYS",
    "CSV_COLUMNS",
    "LOPEX_IDS",
    "PERCENT_THRESHOLD",
    "RT_SUM_TOLERANCE",
    "SIDES",
    "MeasuredFaces",
    "MeasuredSpectrum",
    "check_faces",
    "cli_message",
    "column_mapping",
    "data_dir",
    "lopex",
    "lopex_sample",
    "measured_faces",
    "measured_spectrum",
    "parse_measured",
    "parse_measured_faces",
    "read_measured",
    "read_measured_faces",
]

#: The shipped LOPEX93 spectra by id: the file stems without ``lopex93_``/``_RT``.
LOPEX_IDS = ("0141-0142", "lettuce", "soybean", "tomato", "walnut")

#: How far R + T may exceed 1 before a spectrum is refused: measurement noise of an
#: integrating sphere (LOPEX93's largest R + T is 0.975).
RT_SUM_TOLERANCE = 0.01

_PACKAGE_DATA = ("data", "lopex")
_CHECKOUT_DATA = ("crates", "phyllo-core", "data", "lopex")


@dataclass(frozen=True, eq=False)
class MeasuredSpectrum:
    """One measured spectrum of one side of a leaf: read-only arrays of one length
    (``reflectance`` or ``transmittance`` may be ``None``: not measured), relative
    ``weight`` per wavelength (default 1), the side facing the light, a name and the
    provenance line (the file's first comment)."""

    wavelength_nm: npt.NDArray[np.float64]
    reflectance: npt.NDArray[np.float64] | None
    transmittance: npt.NDArray[np.float64] | None
    weight: npt.NDArray[np.float64]
    side: str = "adaxial"
    name: str = "measured"
    provenance: str = ""

    def replace(self, **changes: Any) -> MeasuredSpectrum:
        """The same spectrum with some fields changed (``side``, ``weight``, ...),
        checked as :func:`measured_spectrum` checks a new one."""
        fields = {
            "wavelength_nm": self.wavelength_nm,
            "reflectance": self.reflectance,
            "transmittance": self.transmittance,
            "weight": self.weight,
            "side": self.side,
            "name": self.name,
            "provenance": self.provenance,
            **changes,
        }
        return measured_spectrum(**fields)

    def select(self, wavelengths_nm: Any) -> MeasuredSpectrum:
        """The same spectrum at some of its wavelengths (each must be one of its own,
        within 1e-9 nm)."""
        want = np.atleast_1d(np.asarray(wavelengths_nm, dtype=np.float64))
        idx = np.searchsorted(self.wavelength_nm, want)
        idx = np.clip(idx, 0, len(self.wavelength_nm) - 1)
        lower = np.clip(idx - 1, 0, None)
        near = np.where(
            np.abs(self.wavelength_nm[lower] - want)
            < np.abs(self.wavelength_nm[idx] - want),
            lower,
            idx,
        )
        missing = np.abs(self.wavelength_nm[near] - want) > 1e-9
        if missing.any():
            raise bad_input(
                f"invalid wavelengths_nm: {want[missing][0]:g} (allowed: wavelengths "
                f"of the measured spectrum {self.name}, "
                f"{self.wavelength_nm[0]:g}-{self.wavelength_nm[-1]:g} nm)"
            )

        def pick(a: Any) -> Any:
            return None if a is None else frozen(a[near])

        return MeasuredSpectrum(
            frozen(want),
            pick(self.reflectance),
            pick(self.transmittance),
            pick(self.weight),
            self.side,
            self.name,
            self.provenance,
        )


def _values(name: str, values: Any, n: int | None) -> npt.NDArray[np.float64]:
    try:
        a = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise bad_input(f"invalid {name}: not numbers (allowed: numbers)") from None
    if a.ndim != 1 or (n is not None and len(a) != n):
        shape = "x".join(map(str, a.shape)) or "a scalar"
        want = "a 1-D array" if n is None else f"{n} values, one per wavelength"
        raise bad_input(f"invalid {name}: {shape} values (allowed: {want})")
    return a


def measured_spectrum(
    wavelength_nm: Any,
    reflectance: Any = None,
    transmittance: Any = None,
    *,
    weight: Any = None,
    side: str = "adaxial",
    name: str = "measured",
    provenance: str = "",
) -> MeasuredSpectrum:
    """A checked :class:`MeasuredSpectrum` from arrays: wavelengths (nm, finite,
    increasing), reflectance and/or transmittance in [0, 1] with
    ``R + T <= 1 + RT_SUM_TOLERANCE``, weights >= 0 (not all zero)."""
    if side not in ("adaxial", "abaxial"):
        raise bad_input(f"invalid side: {side!r} (allowed: adaxial, abaxial)")
    w = _values("wavelength_nm", wavelength_nm, None)
    if len(w) == 0:
        raise bad_input("invalid wavelength_nm: no wavelengths (allowed: at least 1)")
    if not np.isfinite(w).all() or (w <= 0).any():
        bad = w[~(np.isfinite(w) & (w > 0))][0]
        raise bad_input(f"invalid wavelength_nm: {bad:g} (allowed: positive numbers)")
    if (np.diff(w) <= 0).any():
        i = int(np.argmax(np.diff(w) <= 0))
        raise bad_input(
            f"invalid wavelength_nm: {w[i + 1]:g} after {w[i]:g} (allowed: "
            "increasing wavelengths)"
        )
    if reflectance is None and transmittance is None:
        raise bad_input(
            f"invalid measured spectrum {name}: no reflectance or transmittance "
            "(allowed: either or both)"
        )
    out = {}
    for key, values in (("reflectance", reflectance), ("transmittance", transmittance)):
        if values is None:
            out[key] = None
            continue
        a = _values(key, values, len(w))
        bad = ~(np.isfinite(a) & (a >= 0) & (a <= 1))
        if bad.any():
            i = int(np.argmax(bad))
            raise bad_input(
                f"invalid {key}: {a[i]:g} at {w[i]:g} nm (allowed: a fraction in "
                "[0, 1])"
            )
        out[key] = frozen(a)
    if out["reflectance"] is not None and out["transmittance"] is not None:
        total = out["reflectance"] + out["transmittance"]
        if (total > 1 + RT_SUM_TOLERANCE).any():
            i = int(np.argmax(total))
            raise bad_input(
                f"invalid reflectance + transmittance: {total[i]:g} at {w[i]:g} nm "
                f"(allowed: at most 1 + {RT_SUM_TOLERANCE:g}, the noise of a "
                "measurement)"
            )
    if weight is None:
        wt = np.ones(len(w))
    else:
        wt = _values("weight", weight, len(w))
        bad = ~(np.isfinite(wt) & (wt >= 0))
        if bad.any():
            i = int(np.argmax(bad))
            raise bad_input(
                f"invalid weight: {wt[i]:g} at {w[i]:g} nm (allowed: a number >= 0)"
            )
        if not (wt > 0).any():
            raise bad_input("invalid weight: all zero (allowed: some weight > 0)")
    return MeasuredSpectrum(
        frozen(w),
        out["reflectance"],
        out["transmittance"],
        frozen(wt),
        side,
        name,
        provenance,
    )


@dataclass(frozen=True, eq=False)
class MeasuredFaces:
    """The measured faces of one leaf: one :class:`MeasuredSpectrum` per face
    (``adaxial`` first), each at the same wavelengths, fitted together as one leaf
    by :func:`phyllo.invert`."""

    faces: tuple[MeasuredSpectrum, ...]

    @property
    def wavelength_nm(self) -> npt.NDArray[np.float64]:
        return self.faces[0].wavelength_nm

    @property
    def sides(self) -> tuple[str, ...]:
        return tuple(f.side for f in self.faces)

    @property
    def side(self) -> str:
        """The one face's side, or ``"both"``."""
        return self.faces[0].side if len(self.faces) == 1 else "both"

    @property
    def name(self) -> str:
        return self.faces[0].name

    @property
    def provenance(self) -> str:
        return self.faces[0].provenance

    def face(self, side: str) -> MeasuredSpectrum:
        """The face measured with ``side`` toward the light."""
        for f in self.faces:
            if f.side == side:
                return f
        raise bad_input(
            f"invalid side: {side} (measured {self.name} has "
            f"{', '.join(self.sides)}; allowed: a face it has)"
        )

    def only(self, side: str | None) -> MeasuredFaces:
        """The faces ``side`` picks: ``adaxial``, ``abaxial``, ``both`` or ``None``
        (every face measured)."""
        if check_faces(side) is None:
            return self
        if side == "both":
            if len(self.faces) < 2:
                raise bad_input(
                    f"invalid side: both (measured {self.name} has only the "
                    f"{self.faces[0].side} face; allowed: {self.faces[0].side})"
                )
            return self
        return MeasuredFaces((self.face(side),))

    def select(self, wavelengths_nm: Any) -> MeasuredFaces:
        """The same faces at some of their wavelengths."""
        return MeasuredFaces(tuple(f.select(wavelengths_nm) for f in self.faces))


def measured_faces(faces: Any) -> MeasuredFaces:
    """Checked :class:`MeasuredFaces` from measured spectra (or a mapping side ->
    spectrum): at most one per side, every face at the first one's wavelengths."""
    if isinstance(faces, MeasuredFaces):
        return faces
    if isinstance(faces, MeasuredSpectrum):
        faces = [faces]
    items = list(faces.values()) if isinstance(faces, dict) else list(faces)
    if not items:
        raise bad_input(
            "invalid measured: no faces (allowed: adaxial, abaxial or both)"
        )
    seen = [f.side for f in items]
    for side in SIDES:
        if seen.count(side) > 1:
            raise bad_input(
                f"invalid side: {side} given twice for {items[0].name} (allowed: "
                "each face once)"
            )
    items.sort(key=lambda f: SIDES.index(f.side))
    first = items[0]
    for f in items[1:]:
        w0, w1 = first.wavelength_nm, f.wavelength_nm
        n = min(len(w0), len(w1))
        bad = np.flatnonzero(np.abs(w0[:n] - w1[:n]) > 1e-9)
        if bad.size or len(w0) != len(w1):
            # The first row where the two faces part: the smaller wavelength there.
            at = min(w0[bad[0]], w1[bad[0]]) if bad.size else max(w0, w1, key=len)[n]
            raise bad_input(
                f"invalid measured {first.name}: the {f.side} face's wavelengths "
                f"differ from the {first.side} face's (first at {at:g} nm; "
                "allowed: both faces at the same wavelengths)"
            )
    return MeasuredFaces(tuple(items))


def parse_measured(
    text: str,
    name: str = "measured",
    side: str = "adaxial",
    *,
    columns: Any = None,
    percent: bool = False,
) -> MeasuredSpectrum:
    """A measured spectrum from CSV text: a header line, one row per wavelength,
    ``#`` comment lines (the first is the provenance; a later one naming the
    wavelength column before the rows is the header if there is no other) and
    blank lines skipped.

    The header names a wavelength column and a reflectance and/or transmittance
    column (fractions), optionally ``weight`` (relative weights, >= 0) and
    ``side``; other columns (standard errors, absorptance) are ignored. Names are
    matched case-insensitively, surrounding spaces and quotes stripped, with the
    aliases of :data:`COLUMN_ALIASES`: ``wavelength_nm``, ``wavelength``, ``wl``,
    ``lambda``, ``wavelength (nm)``; ``reflectance``, ``r``, ``refl``;
    ``transmittance``, ``t``, ``trans``. Two columns meaning one quantity are
    refused. The delimiter is the header's: comma, semicolon, tab, or (none of
    them) runs of whitespace, the same on every line; a point is the decimal
    separator; cells may be double-quoted.

    ``columns`` maps quantities to the file's own names, ``{"wavelength_nm":
    "Lambda", "reflectance": "Refl"}`` (keys also ``wl``, ``R``, ``T``; or a text
    ``"wl=Lambda,R=Refl"``): a mapped name must be in the header; quantities not
    mapped are found by their aliases. A reflectance or transmittance above
    :data:`PERCENT_THRESHOLD` is refused as percent; ``percent=True`` divides both
    by 100 (then each must be in [0, 1]). A file with a ``side`` column (both
    faces, :func:`parse_measured_faces`) gives its ``side`` face. Every refusal is
    one ``ValueError`` line naming the field, the value and what is allowed.

    >>> m = parse_measured("Wavelength;R\\n500;41.5\\n600;42\\n", percent=True)
    >>> m.reflectance.tolist()
    [0.415, 0.42]
    """
    return parse_measured_faces(
        text, name, side, columns=columns, percent=percent
    ).face(side)


def parse_measured_faces(
    text: str,
    name: str = "measured",
    side: str = "adaxial",
    *,
    columns: Any = None,
    percent: bool = False,
) -> MeasuredFaces:
    """Every face of a measured CSV text (:func:`parse_measured`'s layout,
    ``columns`` and ``percent``): with a ``side`` column (``adaxial`` or
    ``abaxial`` per row, the layout ``phyllo spectrum`` writes), one face per side
    in it, each at the same wavelengths; without one, the file's one face,
    measured on ``side``. The text is read once, in time linear in its size."""
    mapping = column_mapping(columns)
    if not isinstance(percent, (bool, np.bool_)):
        raise bad_input(f"invalid percent: {percent!r} (allowed: True or False)")
    text = text.removeprefix("\ufeff")  # a byte-order mark, as spreadsheets write
    provenance = ""
    lines: list[tuple[int, str, str]] = []
    commented_header = None
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            body = line[1:].strip()
            if not lines and _table._is_header(body, mapping):
                commented_header = (number, body, not provenance)
            if not provenance:
                provenance = body
            continue
        lines.append((number, line, raw))
    if not lines:
        raise bad_input(f"invalid measured file {name}: no header and no rows")
    number, first, raw = lines[0]
    delimiter = _table._delimiter(first)
    cells = _table._cells(first, raw, delimiter)
    body_lines = lines[1:]
    if commented_header is not None and "wavelength_nm" not in _table._resolve(
        cells, mapping, name, delimiter, strict=False
    ):
        # A header written as a comment (``# wavelength_nm,...``), as in LOPEX files.
        number, first, was_provenance = commented_header
        if was_provenance:
            provenance = ""
        delimiter = _table._delimiter(first)
        cells = _table._cells(first, first, delimiter)
        body_lines = lines
    while len(cells) > 1 and not cells[-1].strip():
        cells.pop()  # a trailing delimiter after the last name
    found = _table._resolve(cells, mapping, name, delimiter)
    layout = f"{len(cells)} {_table._layout(delimiter)}-separated columns"
    if "wavelength_nm" not in found:
        if all(_table._is_number(c) for c in cells):
            raise bad_input(
                f"invalid measured file {name}: no wavelength_nm column: line "
                f"{number} {_table._short(first)} is numbers, not a header (allowed: a "
                "header line naming the columns, such as "
                "wavelength_nm,reflectance,transmittance)"
            )
        raise bad_input(
            f"invalid measured file {name}: no wavelength_nm column in the header "
            f"{_table._short(first)} (read as {layout}: {_table._listing([_table._clean(c) for c in cells])}"
            "; allowed: a column named wavelength_nm, wavelength, wl, lambda or "
            f"wavelength (nm), in any case, or one mapped with "
            f"{_table._map_hint('wavelength_nm')})"
        )
    if "reflectance" not in found and "transmittance" not in found:
        raise bad_input(
            f"invalid measured file {name}: no reflectance or transmittance column "
            f"in the header {_table._short(first)} (read as {layout}: "
            f"{_table._listing([_table._clean(c) for c in cells])}; allowed: either or "
            "both, named reflectance, r or refl and transmittance, t or trans, in "
            f"any case, or mapped with {_table._map_hint('reflectance')})"
        )
    rows: list[list[str]] = []
    numbers: list[int] = []
    n = len(cells)
    for row_number, line, raw in body_lines:
        row = _table._cells(line, raw, delimiter)
        if len(row) > n and not any(c.strip() for c in row[n:]):
            del row[n:]  # empty cells after the last column (a trailing delimiter)
        if len(row) != n:
            how = "" if delimiter == "," else f", {_table._layout(delimiter)}-separated"
            raise bad_input(
                f"invalid measured file {name}: line {row_number} has {len(row)} "
                f"cells (allowed: {n}, as the header{how})"
            )
        rows.append(row)
        numbers.append(row_number)
    if not rows:
        raise bad_input(f"invalid measured file {name}: no rows under the header")
    faces: dict[str, npt.NDArray[np.intp]] = {}
    if "side" in found:
        j = found["side"]
        labels = []
        for row_number, row in zip(numbers, rows):
            face = _table._clean(row[j]).lower()
            if face not in SIDES:
                raise bad_input(
                    f"invalid side: {_table._short(row[j])} on line {row_number} of {name} "
                    "(allowed: adaxial, abaxial)"
                )
            labels.append(face)
        where = np.array(labels)
        for face in dict.fromkeys(labels):
            faces[face] = np.flatnonzero(where == face)
    values = {
        key: _table._numbers(key, [row[j] for row in rows], numbers, name)
        for key, j in found.items()
        if key != "side"
    }
    _table._percent(values, numbers, name, percent)
    if not faces:
        return MeasuredFaces((_columns(values, None, name, side, provenance),))
    return measured_faces(
        [_columns(values, idx, name, face, provenance) for face, idx in faces.items()]
    )


def _columns(
    values: dict[str, npt.NDArray[np.float64]],
    rows: npt.NDArray[np.intp] | None,
    name: str,
    side: str,
    provenance: str,
) -> MeasuredSpectrum:
    """One face's spectrum from the file's columns (its ``rows`` of them, or all)."""

    def get(key: str) -> npt.NDArray[np.float64] | None:
        a = values.get(key)
        return a if a is None or rows is None else a[rows]

    return measured_spectrum(
        get("wavelength_nm"),
        get("reflectance"),
        get("transmittance"),
        weight=get("weight"),
        side=side,
        name=name,
        provenance=provenance,
    )


def read_measured(
    path: str | os.PathLike[str],
    side: str = "adaxial",
    name: str | None = None,
    *,
    columns: Any = None,
    percent: bool = False,
) -> MeasuredSpectrum:
    """A measured spectrum from a CSV file (:func:`parse_measured`, its
    ``columns`` and ``percent``); its name defaults to the file's stem.
    ``ValueError`` (one line) if it cannot be read."""
    return read_measured_faces(path, side, name, columns=columns, percent=percent).face(
        side
    )


def read_measured_faces(
    path: str | os.PathLike[str],
    side: str = "adaxial",
    name: str | None = None,
    *,
    columns: Any = None,
    percent: bool = False,
) -> MeasuredFaces:
    """Every face of a measured CSV file (:func:`parse_measured_faces`, its
    ``columns`` and ``percent``); a file without a ``side`` column is one face,
    measured on ``side``."""
    shown = os.fspath(path)
    try:
        text = Path(shown).read_text(encoding="utf-8")
    except OSError as e:
        raise bad_input(
            f"cannot read measured file {shown}: {e.strerror or e}"
        ) from None
    except UnicodeDecodeError:
        raise bad_input(f"invalid measured file {shown}: not UTF-8 text") from None
    stem = Path(shown).stem if name is None else name
    return parse_measured_faces(text, stem, side, columns=columns, percent=percent)


def data_dir() -> Path | None:
    """The directory of the shipped LOPEX93 CSV files: package data
    ``phyllo/data/lopex`` (a wheel) or the source checkout beside ``python/phyllo``
    (an editable install); ``None`` where neither is present."""
    packaged = importlib.resources.files("phyllo").joinpath(*_PACKAGE_DATA)
    if isinstance(packaged, Path) and packaged.is_dir():
        return packaged
    checkout = Path(__file__).resolve().parents[2].joinpath(*_CHECKOUT_DATA)
    return checkout if checkout.is_dir() else None


@functools.lru_cache(maxsize=8)
def lopex(spectrum_id: str) -> MeasuredSpectrum:
    """A shipped LOPEX93 spectrum (adaxial, R and T) by id, one of
    :data:`LOPEX_IDS`; named ``lopex:ID``."""
    if spectrum_id not in LOPEX_IDS:
        raise bad_input(
            f"unknown measured spectrum: {_table._short(spectrum_id)} (allowed: "
            f"{', '.join(LOPEX_IDS)})"
        )
    d = data_dir()
    path = None if d is None else d / f"lopex93_{spectrum_id.replace('-', '_')}_RT.csv"
    if path is None or not path.is_file():
        raise bad_input(
            f"unknown measured spectrum: {_table._short(spectrum_id)} (not shipped with "
            "this installation)"
        )
    return parse_measured(path.read_text(encoding="utf-8"), f"lopex:{spectrum_id}")


def lopex_sample(spectrum: MeasuredSpectrum) -> str | None:
    """The LOPEX93 sample number a shipped spectrum's provenance names, if any."""
    m = re.search(r"(?:LOPEX )?sample (\d{4})", spectrum.provenance)
    return None if m is None else m[1]
