"""The spectral table of both sides, as CSV (one row per wavelength) and JSON."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from phyllo._errors import bad_input

if TYPE_CHECKING:
    from phyllo.spectrophotometer import Spectrum

#: What the spectra are, for the files' descriptions.
SPECTRA_DESCRIPTION = (
    "Directional-hemispherical reflectance and transmittance (the paper's R and T, "
    "fractions 0-1) of the leaf with its adaxial (face) or abaxial (back) side toward "
    "the light, as phyllo's virtual spectrophotometer measures them: the disk emitter "
    "at a nominal 8 degrees of incidence and an integrating sphere, solved by the "
    "exact estimator (no rays; *_se is its discretisation error estimate)."
)

#: The columns of ``<name>-spectra.csv``: one row per wavelength.
CSV_COLUMNS = (
    "wavelength_nm",
    "adaxial_reflectance",
    "adaxial_reflectance_se",
    "adaxial_transmittance",
    "adaxial_transmittance_se",
    "abaxial_reflectance",
    "abaxial_reflectance_se",
    "abaxial_transmittance",
    "abaxial_transmittance_se",
)


def spectra_csv(spectrum: Spectrum) -> str:
    """The spectral table of both sides: :data:`CSV_COLUMNS`, one row per
    wavelength. The cells are those of the spectrum's CSV by the core's writer
    (``phyllo spectrum``'s; the shortest text that reads back exactly), its two
    sides side by side."""
    a, b = spectrum["adaxial"], spectrum["abaxial"]
    if not np.array_equal(a.wavelength_nm, b.wavelength_nm):
        raise bad_input(
            "invalid spectrum: the sides have different wavelengths (allowed: the same)"
        )
    rows = [line.split(",") for line in spectrum.to_text("csv").splitlines()[1:]]
    # side, wavelength_nm, reflectance, reflectance_se, transmittance,
    # transmittance_se, absorptance
    ad = [r for r in rows if r[0] == "adaxial"]
    ab = [r for r in rows if r[0] == "abaxial"]
    lines = [",".join(CSV_COLUMNS)]
    lines += [",".join([x[1], *x[2:6], *y[2:6]]) for x, y in zip(ad, ab)]
    return "\n".join(lines) + "\n"


def spectra_json(spectrum: Spectrum) -> dict[str, Any]:
    """The JSON object of ``phyllo spectrum --format json`` (readable by
    :meth:`phyllo.Spectrum.from_json`) with a ``description`` and ``units``."""
    return {
        "description": SPECTRA_DESCRIPTION,
        "units": {
            "wavelength_nm": "nm",
            "reflectance, transmittance, absorptance, *_se": "fraction (0-1)",
        },
        **spectrum.to_json(),
    }
