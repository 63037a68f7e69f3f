"""The measured leaf spectra that the explorer can draw beside the model: LOPEX93
(JRC Ispra, Hosgood et al. 1995), adaxial side at 8 degrees in an integrating
sphere, 400-2500 nm at 1 nm, as the core ships them (``crates/phyllo-core/data/lopex``,
provenance in ``crates/phyllo-core/data/README.md``).

The Python package has no public reader of these files yet, so they are read here
from wherever the package finds them: package data ``phyllo/data/lopex`` (where a
wheel would carry them) or the source checkout beside ``python/phyllo`` (the editable
install of ``scripts/setup.sh``). Where neither is present the list is empty and the
page says so.
"""

from __future__ import annotations

import functools
import importlib.resources
import re
from pathlib import Path
from typing import Any

import phyllo
from phyllo._errors import bad_input

#: Where the CSV files may be, in order.
_PACKAGE_DATA = ("data", "lopex")
_CHECKOUT_DATA = ("crates", "phyllo-core", "data", "lopex")


def _data_dir() -> Path | None:
    packaged = importlib.resources.files("phyllo").joinpath(*_PACKAGE_DATA)
    if isinstance(packaged, Path) and packaged.is_dir():
        return packaged
    checkout = Path(phyllo.__file__).resolve().parents[2].joinpath(*_CHECKOUT_DATA)
    return checkout if checkout.is_dir() else None


def _spectrum_id(path: Path) -> str:
    """``lopex93_soybean_RT.csv`` -> ``soybean``; ``lopex93_0141_0142_RT.csv`` ->
    ``0141-0142``."""
    stem = path.stem.removeprefix("lopex93_").removesuffix("_RT")
    return stem.replace("_", "-")


def _parse(path: Path) -> dict[str, Any]:
    """``wavelength_nm,reflectance,transmittance`` rows; ``#`` lines and the header
    skipped, the first ``#`` line the provenance (as the core's reader)."""
    provenance = None
    w: list[float] = []
    r: list[float] = []
    t: list[float] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line.startswith("#"):
            if provenance is None:
                provenance = line[1:].strip()
            continue
        if not line or line.startswith("wavelength"):
            continue
        a, b, c = (float(x) for x in line.split(","))
        w.append(a)
        r.append(b)
        t.append(c)
    sid = _spectrum_id(path)
    sample = re.search(r"LOPEX sample (\d+)", provenance or "")
    name = f"LOPEX93 {sid.replace('-', '/')}" + (f" {sample[1]}" if sample else "")
    return {
        "id": sid,
        "name": name,
        "provenance": provenance or "",
        "wavelength_nm": w,
        "reflectance": r,
        "transmittance": t,
    }


@functools.lru_cache(maxsize=1)
def measured_spectra() -> dict[str, dict[str, Any]]:
    """Every shipped measured spectrum by its id (``soybean``, ``0141-0142``, ...):
    ``{"id", "name", "provenance", "wavelength_nm", "reflectance",
    "transmittance"}``, read once."""
    d = _data_dir()
    if d is None:
        return {}
    spectra = (_parse(p) for p in sorted(d.glob("lopex93_*_RT.csv")))
    return {s["id"]: s for s in spectra}


def measured_list() -> list[dict[str, str]]:
    """``{"id", "name", "provenance"}`` of each shipped measured spectrum."""
    return [
        {k: s[k] for k in ("id", "name", "provenance")}
        for s in measured_spectra().values()
    ]


def measured(spectrum_id: str) -> dict[str, Any]:
    """One measured spectrum; ``ValueError`` naming the allowed ids if unknown."""
    spectra = measured_spectra()
    if spectrum_id not in spectra:
        allowed = ", ".join(spectra) or "none shipped with this installation"
        raise bad_input(
            f"unknown measured spectrum: {_short(spectrum_id)} (allowed: {allowed})"
        )
    return spectra[spectrum_id]


def _short(text: str) -> str:
    """A user's text quoted in one line, at most 80 characters (as the core echoes)."""
    t = " ".join(str(text).split())
    return '"' + (t if len(t) <= 80 else t[:77] + "...") + '"'
