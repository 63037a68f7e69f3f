"""The tabulated BDF (a :class:`phyllo.BsdfTable`) as a NumPy ``.npz`` with its axes,
units and the leaf it was built for."""

from __future__ import annotations

import dataclasses
import io
import json
import os
from typing import Any

import numpy as np

from phyllo._errors import bad_input
from phyllo._phyllo import __version__
from phyllo._utils import OutputFile
from phyllo.bsdf import BsdfTable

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


def _table_fields(
    table: BsdfTable,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """A table's array fields and its other (JSON) fields."""
    if not isinstance(table, BsdfTable):
        kind = type(table).__name__
        raise bad_input(f"invalid table: a {kind} (allowed: a phyllo.BsdfTable)")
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
        raise bad_input(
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
            raise bad_input(
                f"invalid table.{n}: shape {arrays[n].shape} (allowed: {want}, "
                f"axes {', '.join(axes)})"
            )
    return arrays, other


def npz_bytes(table: BsdfTable) -> bytes:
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
        "phyllo_version": __version__,
    }
    try:
        text = json.dumps(metadata, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise bad_input(f"invalid table: a field is not plain JSON ({e})") from None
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
    out = OutputFile("path", path)
    out.write(npz_bytes(table))


def read_bdf_npz(path: str | os.PathLike[str]) -> BsdfTable:
    """Read a file of :func:`write_bdf_npz` back into a :class:`phyllo.BsdfTable`.

    ``OSError`` if it cannot be read; ``ValueError`` if it is not such a file.
    """
    where = os.fspath(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            entries = {n: z[n] for n in z.files}
    except (ValueError, EOFError) as e:
        raise bad_input(f"invalid bdf file {where}: not an npz ({e})") from None
    try:
        metadata = json.loads(str(entries.pop("metadata")))
    except (KeyError, json.JSONDecodeError):
        raise bad_input(
            f"invalid bdf file {where}: no metadata (allowed: a file of "
            "phyllo.export.write_bdf_npz)"
        ) from None
    if not isinstance(metadata, dict) or metadata.get("format") != BDF_FORMAT:
        raise bad_input(
            f"invalid bdf file {where}: format {metadata.get('format')!r} "
            f"(allowed: {BDF_FORMAT!r})"
        )
    if metadata.get("version") != BDF_FORMAT_VERSION:
        raise bad_input(
            f"invalid bdf file {where}: version {metadata.get('version')!r} "
            f"(allowed: {BDF_FORMAT_VERSION})"
        )
    entries.pop("side", None)
    for a in entries.values():
        a.setflags(write=False)  # as a table's arrays are
    try:
        return BsdfTable(**entries, **metadata.get("fields", {}))
    except TypeError as e:
        raise bad_input(f"invalid bdf file {where}: {e}") from None
