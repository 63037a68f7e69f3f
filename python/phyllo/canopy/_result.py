"""The canopy's result: its reflectance factors, what 4SAIL was given, and its
figure."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from phyllo._errors import bad_input
from phyllo._result import Result
from phyllo._utils import (
    checked,
    csv_table,
    figure,
    frozen,
    key,
    numbers,
    plot_file,
    png_bytes,
)
from phyllo.bands import BandValues, bands

if TYPE_CHECKING:
    from matplotlib.figure import Figure


class CanopySpectrum(Result):
    """A canopy's reflectance factors from 4SAIL, and what 4SAIL was given.

    ``wavelength_nm`` (nm), ``factors`` (name -> array, in the order asked for;
    also ``result["SDR"]``), ``leaf_reflectance`` and ``leaf_transmittance`` (the
    leaf spectrum exactly as handed to 4SAIL), ``soil_reflectance`` (likewise),
    ``leaf`` (the leaf's parameters), ``instrument`` (how the leaf was measured;
    ``None`` for a given ``leaf_spectrum``), ``parameters`` (the canopy's), and
    ``seconds`` (the time of the call). Arrays are read-only float64.
    :meth:`to_json`, :meth:`from_json`, :meth:`to_text`, :meth:`to_csv` and
    :meth:`save` are ``phyllo canopy``'s JSON and CSV.
    """

    WHAT = "canopy result"

    def __init__(
        self,
        wavelength_nm: Any,
        factors: Mapping[str, Any],
        leaf_reflectance: Any,
        leaf_transmittance: Any,
        soil_reflectance: Any,
        leaf: Mapping[str, Any],
        instrument: Mapping[str, Any] | None,
        parameters: Mapping[str, Any],
        label: str = "leaf",
        seconds: float = math.nan,
    ) -> None:
        super().__init__(leaf, instrument)
        self.wavelength_nm = frozen(wavelength_nm)
        self.factors = {k: frozen(v) for k, v in factors.items()}
        self.leaf_reflectance = frozen(leaf_reflectance)
        self.leaf_transmittance = frozen(leaf_transmittance)
        self.soil_reflectance = frozen(soil_reflectance)
        self.parameters = dict(parameters)
        self.label = label
        self.seconds = seconds

    @property
    def instrument(self) -> dict[str, Any] | None:  # type: ignore[override]
        """How the leaf was measured (a copy); ``None`` for a given spectrum."""
        return None if self._instrument is None else dict(self._instrument)

    @classmethod
    def _from_object(cls, obj: Mapping[str, Any]) -> CanopySpectrum:
        leaf = checked(key(obj, "leaf", cls.WHAT), Mapping, "leaf", "an object")
        instrument = obj.get("instrument")
        if instrument is not None:
            checked(instrument, Mapping, "instrument", "an object or null")
        parameters = checked(
            key(obj, "canopy_parameters", cls.WHAT),
            Mapping,
            "canopy_parameters",
            "an object",
        )
        parts = {}
        for name in ("leaf_spectrum", "soil_spectrum", "canopy"):
            parts[name] = checked(key(obj, name, cls.WHAT), Mapping, name, "an object")

        def column(part: str, name: str) -> list[float]:
            return numbers(key(parts[part], name, part), f"{part}.{name}")

        factors = {
            k: column("canopy", k) for k in parts["canopy"] if k != "wavelength_nm"
        }
        return cls(
            column("canopy", "wavelength_nm"),
            factors,
            column("leaf_spectrum", "reflectance"),
            column("leaf_spectrum", "transmittance"),
            column("soil_spectrum", "reflectance"),
            leaf,
            instrument,
            parameters,
            label=str(leaf.get("model", "given")),
        )

    def __getitem__(self, factor: str) -> np.ndarray:
        try:
            return self.factors[factor.upper()]
        except KeyError:
            raise KeyError(
                f"no {factor!r} factor in this result (computed: {', '.join(self.factors)})"
            ) from None

    def __repr__(self) -> str:
        w = self.wavelength_nm
        return (
            f"<CanopySpectrum {', '.join(self.factors)} of {self.label}: LAI "
            f"{self.parameters.get('lai')}, {len(w)} wavelengths, {w[0]:g}-{w[-1]:g} nm>"
        )

    def bands(self, sensor: str | Any = "sentinel2a", **kwargs: Any) -> BandValues:
        """The factors' band values for ``sensor`` (:func:`phyllo.bands`)."""
        return bands(self, sensor, **kwargs)

    def to_json(self, bands: BandValues | None = None) -> dict[str, Any]:
        """``{"leaf", "instrument", "canopy_parameters", "leaf_spectrum": {
        "wavelength_nm", "reflectance", "transmittance"}, "soil_spectrum": {
        "wavelength_nm", "reflectance"}, "canopy": {"wavelength_nm", <factor>: [...]},
        "bands": {...}}`` (``bands`` only when given: ``BandValues.to_json()``)."""
        w = self.wavelength_nm.tolist()
        out: dict[str, Any] = {
            "leaf": self.leaf,
            "instrument": self.instrument,
            "canopy_parameters": self.parameters,
            "leaf_spectrum": {
                "wavelength_nm": w,
                "reflectance": self.leaf_reflectance.tolist(),
                "transmittance": self.leaf_transmittance.tolist(),
            },
            "soil_spectrum": {
                "wavelength_nm": w,
                "reflectance": self.soil_reflectance.tolist(),
            },
            "canopy": {
                "wavelength_nm": w,
                **{k: v.tolist() for k, v in self.factors.items()},
            },
        }
        if bands is not None:
            out["bands"] = bands.to_json()
        return out

    def to_text(self, format: str = "csv", bands: BandValues | None = None) -> str:
        """``phyllo canopy``'s text: ``format`` ``"csv"`` (:meth:`to_csv`) or
        ``"json"`` (:meth:`to_json`, indented, with a final newline)."""
        if format == "json":
            return json.dumps(self.to_json(bands), indent=2) + "\n"
        if format != "csv":
            raise bad_input(f'invalid format: {format!r} (allowed: "csv" or "json")')
        return csv_table(
            {
                "wavelength_nm": self.wavelength_nm,
                **self.factors,
                "leaf_reflectance": self.leaf_reflectance,
                "leaf_transmittance": self.leaf_transmittance,
                "soil_reflectance": self.soil_reflectance,
            }
        )

    def to_csv(self, path: str | os.PathLike[str] | None = None) -> str:
        """Columns ``wavelength_nm, <factor>..., leaf_reflectance,
        leaf_transmittance, soil_reflectance``, one row per wavelength, numbers as
        the command line's CSVs write them (the shortest text that reads back
        exactly). Returns the text; with ``path`` also writes it (atomically for a
        regular file: :meth:`save`)."""
        return super().to_csv(path)

    def plot(
        self,
        path: str | os.PathLike[str] | None = None,
        bands: BandValues | None = None,
    ) -> Figure:
        """The canopy's factor(s) against wavelength, with the leaf's R and T and
        the soil handed to 4SAIL (thin lines) and, with ``bands``, each band's value
        as a bar across its full width at half maximum. With ``path`` (a ``.png``),
        saved there off-screen as the command line writes its files. Needs
        matplotlib."""
        return plot_canopy(self, path=path, bands=bands)


def plot_canopy(
    canopy: CanopySpectrum,
    path: str | os.PathLike[str] | None = None,
    bands: BandValues | None = None,
) -> Figure:
    """See :meth:`CanopySpectrum.plot`."""
    out = plot_file(path)
    fig = canopy_figure(canopy, bands, offscreen=out is not None)
    if out is not None:
        out.write(png_bytes(fig))
    return fig


def canopy_figure(
    canopy: CanopySpectrum, bands: BandValues | None, offscreen: bool
) -> Figure:
    """Draw :meth:`CanopySpectrum.plot`'s figure: off-screen (Agg, leaving
    pyplot's state alone) or through pyplot."""
    fig, ax = figure(offscreen, 1, 1, (10.0, 5.0))
    w = canopy.wavelength_nm
    colours = {"SDR": "C0", "BHR": "C1", "DHR": "C2", "HDR": "C4"}
    for name, v in canopy.factors.items():
        ax.plot(w, v, color=colours.get(name), lw=1.6, label=f"canopy {name}")
    ax.plot(w, canopy.leaf_reflectance, color="0.45", lw=0.8, ls="--", label="leaf R")
    ax.plot(w, canopy.leaf_transmittance, color="0.45", lw=0.8, ls=":", label="leaf T")
    ax.plot(w, canopy.soil_reflectance, color="#8c564b", lw=0.8, label="soil")
    if bands is not None:
        for name, values in bands.values.items():
            colour = colours.get(name, "k")
            for i, band in enumerate(bands.names):
                c, half = bands.centre_nm[i], 0.5 * bands.fwhm_nm[i]
                ax.plot(
                    [c - half, c + half],
                    [values[i]] * 2,
                    color=colour,
                    lw=4.0,
                    alpha=0.55,
                    solid_capstyle="butt",
                )
                ax.plot([c], [values[i]], "o", color=colour, ms=3.5)
                ax.annotate(
                    band,
                    (c, values[i]),
                    textcoords="offset points",
                    xytext=(0, 5),
                    ha="center",
                    fontsize=7,
                )
        ax.plot(
            [],
            [],
            color=colours.get(next(iter(bands.values)), "k"),
            lw=4.0,
            alpha=0.55,
            label=f"{bands.sensor} bands (bar: FWHM)",
        )
    p = canopy.parameters
    ax.set_title(
        f"4SAIL canopy of {canopy.label} leaves ({p.get('leaf_sides') or 'given'} "
        f"spectrum): LAI {p['lai']:g}, mean leaf angle {p['lidfa']:g} deg, "
        f"sun {p['sun_zenith_deg']:g} deg, view {p['view_zenith_deg']:g} deg, "
        f"{p['soil']} soil",
        fontsize="small",
        loc="left",
    )
    ax.set_xlabel("wavelength (nm)")
    ax.set_ylabel("reflectance factor / leaf fraction")
    ax.set_xlim(w[0], w[-1])
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    fig.legend(loc="outside lower center", ncols=5, fontsize="small", frameon=False)
    return fig
