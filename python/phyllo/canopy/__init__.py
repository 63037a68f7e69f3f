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
``abmu`` (the presets ``soybean-0219`` and ``corn-0141``); 400-700 nm, its range, for
the 1997 model ``abm97`` (``soybean-1997``), whose leaf absorbs by chlorophyll and
carotenoids only. Band values of such a canopy exist only
for bands inside 400-700 nm (:mod:`phyllo.bands` refuses the others). A precomputed
``leaf_spectrum`` is interpolated linearly onto the 1-nm wavelengths it covers
(used as it is when it already lies on them); the soil spectrum must cover them.

Bad input raises :class:`ValueError` with one line naming the field, its value and
what is allowed. From the shell: ``python -m phyllo.canopy`` (``phyllo canopy``),
``--help`` for its options; its ``--out`` and ``--plot`` are checked before the work
and written together at the end, and SIGINT or SIGTERM stop it with one line, exit
status 130 or 143 and nothing written.

The parts: :mod:`phyllo.canopy._inputs` (the canopy's parameters, the leaf and soil
spectra on the grid), :mod:`phyllo.canopy._sail` (the call of 4SAIL),
:mod:`phyllo.canopy._result` (:class:`CanopySpectrum` and its figure) and
:mod:`phyllo.canopy._cli` (the command line).
"""

from phyllo.canopy._cli import main
from phyllo.canopy._inputs import (
    FACTORS,
    LEAF_SIDES,
    SAIL_GRID_NM,
    SOILS,
    canopy_parameters,
    read_soil_csv,
    soil_spectrum,
)
from phyllo.canopy._result import CanopySpectrum, plot_canopy
from phyllo.canopy._sail import sail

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
