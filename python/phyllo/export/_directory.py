"""The export of a leaf into one directory: what to write, the checks before any
work, the computations, then every file at once."""

from __future__ import annotations

import contextlib
import json
import os
import re
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

from phyllo._errors import bad_input
from phyllo._phyllo import Leaf, __version__
from phyllo._utils import OutputFile, check_output_dir, wavelength_span, write_files
from phyllo.bsdf import Bsdf
from phyllo.colours import srgb_colours
from phyllo.export._bdf import npz_bytes
from phyllo.export._pbrt import (
    PBRT_RANGE_NM,
    check_increasing,
    pbrt_snippet,
    pbrt_spectrum_text,
)
from phyllo.export._tables import (
    CSV_COLUMNS,
    SPECTRA_DESCRIPTION,
    spectra_csv,
    spectra_json,
)
from phyllo.gltf import gltf_files
from phyllo.spectrophotometer import spectrum as measure_spectrum

if TYPE_CHECKING:
    import numpy.typing as npt

#: What :func:`export` can write.
WHAT = ("spectra", "colours", "bdf", "gltf")

_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]*")


def check_what(what: Iterable[str] | str) -> tuple[str, ...]:
    items = [what] if isinstance(what, str) else list(what)
    items = [w.strip() for i in items for w in i.split(",")]
    bad = [w for w in items if w not in WHAT]
    if bad or not items:
        raise bad_input(
            f"invalid what: {','.join(items)!r} (allowed: one or more of "
            f"{', '.join(WHAT)}, comma-separated)"
        )
    return tuple(w for w in WHAT if w in items)


def check_name(name: str) -> str:
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise bad_input(
            f"invalid name: {name!r} (allowed: letters, digits, '.', '_' and '-', "
            "not starting with '.' or '-')"
        )
    return name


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
        (``<name>-colours.json``), ``"bdf"`` (``<name>-bdf.npz``) and ``"gltf"``
        (``<name>.glb``, a leaf quad, and ``<name>-materials.gltf``: glTF 2.0
        materials with ``KHR_materials_diffuse_transmission``, see
        :mod:`phyllo.gltf`); default all. The colours and glTF need 400-700 nm.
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
    KeyboardInterrupt
        On Ctrl-C: nothing is written either (every file is written at the end,
        all renames after all writes).
    """
    what = check_what(what)
    name = check_name(name)
    out = check_output_dir("output directory", out_dir)
    files: dict[str, tuple[bytes, str]] = {}
    index: dict[str, Any] = {
        "description": f"phyllo export of the leaf {name!r} for renderers",
        "phyllo_version": __version__,
        "leaf": leaf.to_dict(),
    }
    spec = None
    if "spectra" in what or "colours" in what or "gltf" in what:
        spec = measure_spectrum(
            leaf,
            side="both",
            wavelengths_nm=wavelengths_nm,
            estimator="exact",
            threads=threads,
        )
        w = spec["adaxial"].wavelength_nm
        check_increasing("wavelengths", w, "strictly increasing")
        index["spectra"] = {"description": SPECTRA_DESCRIPTION, **spec.instrument}
        if "colours" in what:
            colours = srgb_colours(spec)  # checks the coverage before anything else
        if "gltf" in what:
            files.update(gltf_files(leaf, name=name, spectrum=spec))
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
                        f"phyllo {__version__}: {name}, {side} side toward "
                        f"the light, hemispherical {quantity} (fraction)\n"
                        f"{SPECTRA_DESCRIPTION}\n"
                        f"Samples: {wavelength_span(s.wavelength_nm)}.{held}\n"
                        "wavelength_nm value"
                    )
                    text = pbrt_spectrum_text(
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
                pbrt_snippet(name, spec.leaf).encode(),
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
            npz_bytes(table),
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
    everything = {f: data for f, (data, _) in files.items()}
    everything["index.json"] = (json.dumps(index, indent=1) + "\n").encode()
    created = not os.path.isdir(out)
    if created:
        os.mkdir(out)
    try:
        write_files(
            (OutputFile(f, os.path.join(out, f)), data)
            for f, data in everything.items()
        )
    except BaseException:
        if created:
            with contextlib.suppress(OSError):
                os.rmdir(out)
        raise
    return index
