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
  wavelengths), as a NumPy ``.npz`` with its axes, units and leaf
  (:func:`write_bdf_npz`, :func:`read_bdf_npz`);
* glTF 2.0 materials of both faces (``KHR_materials_diffuse_transmission``) and a
  leaf quad wearing them (:mod:`phyllo.gltf`);
* ``index.json``, what was written.

Every file is written atomically (a temporary file, then a rename), and only after
every computation succeeded, the renames after every write. From the shell:
``phyllo export ...`` (which becomes ``python -m phyllo.export ...``); ``--help``
lists the options. SIGINT or SIGTERM stop it with one line, exit status 130 or 143
and no file written.

The parts: :mod:`phyllo.export._pbrt` (pbrt-v4 spectrum files and materials),
:mod:`phyllo.colours` (colours, shared with :mod:`phyllo.gltf`),
:mod:`phyllo.export._tables` (the spectral table), :mod:`phyllo.export._bdf` (the
tabulated BDF), :mod:`phyllo.export._directory` (the export) and
:mod:`phyllo.export._cli` (the command line).
"""

from phyllo.colours import (
    COLOUR_COVERAGE_NM,
    COLOUR_MAX_GAP_NM,
    COLOUR_RANGE_NM,
    COLOURS,
    ILLUMINANT,
    OBSERVER,
    colorimetry,
    srgb_colour,
    srgb_colours,
)
from phyllo.export._bdf import (
    BDF_AXES,
    BDF_CONVENTIONS,
    BDF_FORMAT,
    BDF_FORMAT_VERSION,
    read_bdf_npz,
    write_bdf_npz,
)
from phyllo.export._cli import main, parse_grid
from phyllo.export._directory import WHAT, export
from phyllo.export._pbrt import PBRT_RANGE_NM, read_pbrt_spectrum, write_pbrt_spectrum
from phyllo.export._tables import (
    CSV_COLUMNS,
    SPECTRA_DESCRIPTION,
    spectra_csv,
    spectra_json,
)

__all__ = [
    "BDF_AXES",
    "BDF_CONVENTIONS",
    "BDF_FORMAT",
    "BDF_FORMAT_VERSION",
    "COLOURS",
    "COLOUR_COVERAGE_NM",
    "COLOUR_MAX_GAP_NM",
    "COLOUR_RANGE_NM",
    "CSV_COLUMNS",
    "ILLUMINANT",
    "OBSERVER",
    "PBRT_RANGE_NM",
    "SPECTRA_DESCRIPTION",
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
