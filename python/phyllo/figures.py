"""The paper's Figures 5-8 as ``phyllo figures`` draws them (needs matplotlib).

``phyllo figures --out DIR`` runs the instruments in the core, writes the numbers and
a Markdown report, and draws the figures through ``python -m phyllo.plot``:

- Figure 5, :func:`plot_figure5`: the modelled adaxial reflectance, transmittance and
  ``1 - T`` against a measured spectrum (LOPEX93 soybean 0116, shipped with phyllo);
- Figure 6, :func:`phyllo.plot.plot_spectrum`: face versus back;
- Figure 7, :func:`phyllo.plot.plot_gonio`: BRDF and BTDF in the plane of incidence;
- Figure 8, :func:`phyllo.plot.plot_interactions`: interactions per ray.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from phyllo._errors import bad_input
from phyllo._utils import (
    BAND_SE,
    checked,
    figure,
    key,
    need_matplotlib,
    numbers,
    plot_file,
    png_bytes,
)
from phyllo.spectrophotometer import Spectrum

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def plot_figure5(
    data: Mapping[str, Any], path: str | os.PathLike[str] | None = None
) -> Figure:
    """Modelled against measured spectral curves (the paper's Fig. 5).

    Two panels against wavelength (nm): (a) reflectance ``R`` and ``1 - T``, whose
    gap is the absorptance, (b) transmittance ``T``; the model (adaxial side) solid
    with +-2 standard error bands, the measured curve dashed in black.

    Parameters
    ----------
    data
        A ``phyllo spectrum --format json`` object with an adaxial result and a
        ``measured`` object (``name``, ``provenance``, ``wavelength_nm``,
        ``reflectance``, ``transmittance``), as ``phyllo figures`` writes to
        ``figure5.json``.
    path
        If given, save the figure there as a PNG (a ``.png`` path, checked before
        drawing), off-screen.

    Returns
    -------
    matplotlib.figure.Figure
    """
    out = plot_file(path)
    need_matplotlib()
    data = checked(data, Mapping, "figure 5 data", "a JSON object")
    spectrum = Spectrum.from_json(data)
    if "adaxial" not in spectrum:
        raise bad_input(
            "invalid results: no adaxial side (allowed: one adaxial result)"
        )
    face = spectrum["adaxial"]
    measured = checked(
        key(data, "measured", "figure 5 data"), Mapping, "measured", "an object"
    )
    wm = np.array(
        numbers(key(measured, "wavelength_nm", "measured"), "measured.wavelength_nm")
    )
    rm = np.array(
        numbers(key(measured, "reflectance", "measured"), "measured.reflectance")
    )
    tm = np.array(
        numbers(key(measured, "transmittance", "measured"), "measured.transmittance")
    )
    name = str(measured.get("name", "measured"))
    fig, axes = figure(out is not None, 1, 2, (10.0, 4.2))
    w = face.wavelength_nm
    curves = (
        (axes[0], "R", face.reflectance, face.reflectance_se, rm),
        (axes[0], "1 - T", 1.0 - face.transmittance, face.transmittance_se, 1.0 - tm),
        (axes[1], "T", face.transmittance, face.transmittance_se, tm),
    )
    for a, label, v, se, meas in curves:
        (line,) = a.plot(w, v, "-", label=f"{label}, model")
        a.fill_between(
            w,
            v - BAND_SE * se,
            v + BAND_SE * se,
            color=line.get_color(),
            alpha=0.25,
            linewidth=0,
        )
        a.plot(
            wm,
            meas,
            "--",
            color=line.get_color(),
            linewidth=1.0,
            label=f"{label}, {name}",
        )
    titles = ("(a) reflectance and 1 - transmittance", "(b) transmittance")
    for a, title in zip(axes, titles):
        a.set_xlabel("wavelength (nm)")
        a.set_xlim(w[0], w[-1])
        a.set_ylim(0.0, 1.0 if a is axes[0] else None)
        a.set_title(title, fontsize="small", loc="left")
        a.grid(True, alpha=0.3)
        a.legend(fontsize="x-small")
    axes[1].set_ylim(bottom=0.0)
    inst = spectrum.instrument
    fig.suptitle(
        f"{spectrum.leaf.get('model', 'leaf')}, adaxial side, {inst.get('source', '')} "
        f"source at {inst.get('incidence_deg', '')} deg, {inst.get('rays', 0):,} rays, "
        f"against {name} (not the paper's leaf: a qualitative comparison)",
        fontsize="small",
    )
    if out is not None:
        out.write(png_bytes(fig))
    return fig
