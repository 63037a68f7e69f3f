"""phyllo: a Monte Carlo model of light in plant leaves (Baranoski & Rokne 1997).

A leaf is a model and its parameters (:class:`Leaf`); an instrument measures it:
:func:`spectrum` is the virtual spectrophotometer with an integrating sphere, which
returns a :class:`Spectrum` of reflectance, transmittance and absorptance with
their standard errors, per side of the leaf facing the light.

:func:`goniophotometer` is the virtual goniophotometer: BRDF and BTDF per patch of a
collector sphere, as a :class:`BDF` of numpy arrays; :func:`interactions` histograms
the interface visits per ray (:class:`Interactions`). :class:`Bsdf` is the leaf as a
renderer's BSDF: ``sample`` by the model's walk, ``eval``/``pdf`` from a table
(:class:`BsdfTable`); ``phyllo.mitsuba`` registers it with Mitsuba 3. Each result has ``.plot()``
(the paper's Figures 7 and 8) and ``.to_json()``/``.to_csv()`` (the CLI's formats).

>>> import phyllo
>>> leaf = phyllo.Leaf.preset("soybean-1997")
>>> spec = phyllo.spectrum(leaf, side="both", wavelengths_nm=[550.0], rays=10_000)
>>> spec["adaxial"].reflectance.shape
(1,)

Every bad value raises :class:`ValueError` with one line naming the field, the value
and what is allowed; Ctrl-C stops a run with :class:`KeyboardInterrupt`.
"""

from phyllo._phyllo import MODELS, Leaf, __version__, presets, rays_for_tolerance
from phyllo.bsdf import Bsdf, BsdfSample, BsdfTable
from phyllo.goniophotometer import BDF, goniophotometer
from phyllo.interactions import Interactions, interactions
from phyllo.spectrophotometer import (
    SIDES,
    PathSet,
    SideSpectrum,
    Spectrum,
    spectrum,
    walk,
)

__all__ = [
    "BDF",
    "MODELS",
    "SIDES",
    "Bsdf",
    "BsdfSample",
    "BsdfTable",
    "Interactions",
    "Leaf",
    "PathSet",
    "SideSpectrum",
    "Spectrum",
    "__version__",
    "goniophotometer",
    "interactions",
    "presets",
    "rays_for_tolerance",
    "spectrum",
    "walk",
]
