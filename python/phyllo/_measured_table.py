"""The table reader behind :mod:`phyllo.measured`: a measured spectrum's header
(names in any case, quoted, with aliases, or mapped by ``columns=``), its delimiter
(comma, semicolon, tab or whitespace, from the header line), its cells as numbers,
and percent refused or read. One-line ``ValueError`` naming the field, the value and
what is allowed."""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from phyllo._errors import bad_input

#: The columns a measured CSV may have (``side``: the face each row was measured
#: on, ``adaxial`` or ``abaxial``, as ``phyllo spectrum`` writes it).
CSV_COLUMNS = ("side", "wavelength_nm", "reflectance", "transmittance", "weight")

#: The faces of a leaf, in the order a two-face result lists them.
SIDES = ("adaxial", "abaxial")

#: The header names of each column, matched case-insensitively with surrounding
#: spaces and quotes stripped and inner runs of spaces read as one (``Wavelength_nm``,
#: ``"R"``, ``Wavelength (nm)``); a header naming a column twice is refused.
COLUMN_ALIASES: dict[str, tuple[str, ...]] = {
    "side": ("side",),
    "wavelength_nm": (
        "wavelength_nm",
        "wavelength",
        "wl",
        "lambda",
        "nm",
        "wavelength (nm)",
        "wavelength(nm)",
        "wavelength [nm]",
    ),
    "reflectance": ("reflectance", "r", "refl"),
    "transmittance": ("transmittance", "t", "trans"),
    "weight": ("weight",),
}

#: The keys of a column mapping (``columns=``, ``--columns``): the columns' own
#: names and the short ``wl``, ``R``, ``T`` (in any case).
COLUMN_KEYS: dict[str, str] = {
    **{k: k for k in CSV_COLUMNS},
    "wl": "wavelength_nm",
    "r": "reflectance",
    "t": "transmittance",
}

#: A reflectance or transmittance above this in a file is refused as percent
#: (unless ``percent=True``): no leaf reflects or transmits more than it receives.
PERCENT_THRESHOLD = 1.5

_ALIAS = {a: key for key, names in COLUMN_ALIASES.items() for a in names}
_SHORT = {"wavelength_nm": "wl", "reflectance": "R", "transmittance": "T"}
_KEYS_ALLOWED = (
    "wavelength_nm or wl, reflectance or R, transmittance or T, weight, side"
)
#: The delimiters a header may use, by precedence where two are as frequent; a
#: header with none of them is split at runs of spaces and tabs.
_DELIMITERS = {"\t": "tab", ";": "semicolon", ",": "comma"}


def _clean(cell: str) -> str:
    """A cell without surrounding spaces and one pair of surrounding quotes."""
    c = cell.strip()
    if len(c) >= 2 and c[0] == c[-1] and c[0] in "\"'":
        c = c[1:-1].strip()
    return c


def _key(cell: str) -> str:
    """A header cell as it is matched: cleaned, lower case, inner spaces one."""
    return " ".join(_clean(cell).split()).lower()


def _map_hint(key: str) -> str:
    """The Python words of a mapping of ``key`` (:func:`cli_message` and
    :func:`api_message` have the command line's and a request's)."""
    return f'columns={{"{key}": NAME}}'


def cli_message(message: str) -> str:
    """A reader's message in a command line's words: ``percent=True`` as
    ``--percent``, ``columns={"reflectance": NAME}`` as ``--columns R=NAME``."""
    message = message.replace("percent=True", "--percent")
    for key in CSV_COLUMNS:
        message = message.replace(
            _map_hint(key), f"--columns {_SHORT.get(key, key)}=NAME"
        )
    return message


def api_message(message: str) -> str:
    """A reader's message in a JSON request's words (``phyllo serve``):
    ``percent=True`` as ``"percent": true``, ``columns={...}`` as ``"columns":
    {...}``."""
    message = message.replace("percent=True", '"percent": true')
    for key in CSV_COLUMNS:
        message = message.replace(_map_hint(key), f'"columns": {{"{key}": NAME}}')
    return message


def column_mapping(columns: Any) -> dict[str, str]:
    """A checked column mapping ``{column: header name}``, its keys the reader's
    columns (:data:`CSV_COLUMNS`, or ``wl``, ``R``, ``T``): from a mapping
    (``{"wavelength_nm": "Lambda", "R": "Refl"}``), a text ``"wl=Lambda,R=Refl"``
    (as ``--columns`` takes it) or ``None`` (no mapping: ``{}``)."""
    if columns is None:
        return {}
    if isinstance(columns, str):
        items = []
        for item in columns.split(","):
            if not item.strip():
                continue
            k, sep, v = item.partition("=")
            if not sep or not k.strip() or not v.strip():
                raise bad_input(
                    f"invalid columns: {item.strip()!r} (allowed: KEY=COLUMN,... with "
                    f"keys {_KEYS_ALLOWED})"
                )
            items.append((k.strip(), v))
    elif isinstance(columns, Mapping):
        items = list(columns.items())
    else:
        raise bad_input(
            f"invalid columns: {type(columns).__name__} (allowed: a mapping "
            "{column: header name} or a text KEY=COLUMN,...)"
        )
    out: dict[str, str] = {}
    given: dict[str, str] = {}
    for k, v in items:
        key = COLUMN_KEYS.get(k.strip().lower()) if isinstance(k, str) else None
        if key is None:
            raise bad_input(
                f"invalid columns: unknown key {k!r} (allowed: {_KEYS_ALLOWED})"
            )
        if not isinstance(v, str) or not _clean(v):
            raise bad_input(
                f"invalid columns: {k}={v!r} (allowed: a header name of the file)"
            )
        if key in out:
            raise bad_input(
                f"invalid columns: {given[key]} and {k} both map {key} (allowed: one "
                "name per column)"
            )
        out[key] = _clean(v)
        given[key] = k
    seen: dict[str, str] = {}
    for key, v in out.items():
        if _key(v) in seen:
            raise bad_input(
                f"invalid columns: {seen[_key(v)]} and {key} both name {_short(v)} "
                "(allowed: one file column each)"
            )
        seen[_key(v)] = key
    return out


def _delimiter(header: str) -> str | None:
    """The delimiter of a header line: the most frequent of tab, semicolon and
    comma outside double quotes (ties in that order), or ``None``: runs of
    whitespace."""
    bare = re.sub(r'"[^"]*"', "", header)
    best = max(_DELIMITERS, key=bare.count)
    return best if bare.count(best) else None


def _split(line: str, delimiter: str | None) -> list[str]:
    """The cells of one line (double quotes may hold a delimiter)."""
    if '"' not in line:
        return line.split() if delimiter is None else line.split(delimiter)
    if delimiter is None:
        line, delimiter = line.replace("\t", " "), " "
    return next(csv.reader([line], delimiter=delimiter, skipinitialspace=True))


def _cells(line: str, raw: str, delimiter: str | None) -> list[str]:
    """The cells of a line (of ``raw`` for tabs: leading and trailing tabs mark
    empty cells)."""
    return _split(raw.strip("\r\n") if delimiter == "\t" else line, delimiter)


def _listing(cells: list[str]) -> str:
    """The header's cells, quoted, at most 12 of them."""
    shown = [_short(c) for c in cells[:12]]
    more = f" and {len(cells) - 12} more" if len(cells) > 12 else ""
    return ", ".join(shown) + more


def _layout(delimiter: str | None) -> str:
    return "whitespace" if delimiter is None else _DELIMITERS[delimiter]


def _resolve(
    cells: list[str],
    mapping: dict[str, str],
    name: str,
    delimiter: str | None,
    strict: bool = True,
) -> dict[str, int]:
    """The index of each column the header names: the mapped ones by their names
    (exactly, else case-insensitively), the others by :data:`COLUMN_ALIASES`;
    header cells a mapping claims are not read as anything else. ``strict=False``
    (a comment line tried as the header) refuses nothing and finds what it can."""
    stripped = [_clean(c) for c in cells]
    keys = [_key(c) for c in cells]
    found: dict[str, int] = {}
    for key, want in mapping.items():
        hits = [j for j, c in enumerate(stripped) if c == want]
        if not hits:
            hits = [j for j, k in enumerate(keys) if k == _key(want)]
        if len(hits) == 1:
            found[key] = hits[0]
        elif strict:
            what = "is not a column" if not hits else f"names {len(hits)} columns"
            raise bad_input(
                f"invalid columns: {key}={_short(want)} {what} of {name} (its "
                f"{len(cells)} {_layout(delimiter)}-separated columns: "
                f"{_listing(stripped)}; allowed: one of them)"
            )
    claimed = set(found.values())
    for j, k in enumerate(keys):
        key = _ALIAS.get(k)
        if key is None or key in mapping or j in claimed:
            continue
        if key in found:
            if not strict:
                continue
            raise bad_input(
                f"invalid measured file {name}: columns {_short(stripped[found[key]])} "
                f"and {_short(stripped[j])} both mean {key} (allowed: one {key} "
                f"column; pick one with {_map_hint(key)})"
            )
        found[key] = j
    return found


def _is_header(line: str, mapping: dict[str, str]) -> bool:
    """Whether a comment's text names a wavelength and a reflectance or
    transmittance column (a header written as a comment)."""
    found = _resolve(_split(line, _delimiter(line)), mapping, "", None, strict=False)
    return "wavelength_nm" in found and bool(
        {"reflectance", "transmittance"} & set(found)
    )


def _is_number(cell: str) -> bool:
    try:
        float(_clean(cell))
    except ValueError:
        return False
    return True


def _numbers(
    key: str, cells: list[str], numbers: list[int], name: str
) -> npt.NDArray[np.float64]:
    """A column's cells as numbers (an empty cell: NaN, refused later)."""
    out = np.empty(len(cells))
    for i, cell in enumerate(cells):
        c = _clean(cell)
        try:
            out[i] = float(c) if c else math.nan
        except ValueError:
            hint = ", with a decimal point" if "," in c else ""
            raise bad_input(
                f"invalid {key}: {_short(cell)} on line {numbers[i]} of {name} "
                f"(allowed: a number{hint})"
            ) from None
    return out


def _percent(
    values: dict[str, npt.NDArray[np.float64]],
    numbers: list[int],
    name: str,
    percent: bool,
) -> None:
    """Refuse percent read as fractions (the first in the file), or, with
    ``percent``, divide reflectance and transmittance by 100 in place."""
    keys = [k for k in ("reflectance", "transmittance") if k in values]
    if percent:
        for k in keys:
            values[k] /= 100.0
        return
    first = None
    for k in keys:
        a = values[k]
        bad = np.flatnonzero(np.isfinite(a) & (a > PERCENT_THRESHOLD))
        if bad.size and (first is None or bad[0] < first[1]):
            first = (k, int(bad[0]))
    if first is not None:
        k, i = first
        raise bad_input(
            f"invalid {k}: {values[k][i]:g} on line {numbers[i]} of {name} looks like "
            "percent (allowed: fractions 0-1; pass percent=True or divide by 100)"
        )


def _short(text: str) -> str:
    """A text quoted in one line, at most 80 characters (as the core echoes)."""
    t = " ".join(str(text).split())
    return '"' + (t if len(t) <= 80 else t[:77] + "...") + '"'


def check_faces(side: str | None) -> str | None:
    """``side`` if it names faces to fit (``adaxial``, ``abaxial``, ``both``, or
    ``None`` for every face measured), else a one-line ``ValueError``."""
    if side is not None and side not in (*SIDES, "both"):
        raise bad_input(f"invalid side: {side!r} (allowed: adaxial, abaxial, both)")
    return side
