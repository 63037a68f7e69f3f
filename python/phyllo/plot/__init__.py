"""Figures of phyllo's results (needs matplotlib: ``pip install 'phyllo[plot]'``).

:func:`plot_spectrum` draws the paper's Figures 5 and 6. The module also runs for the
``phyllo`` command-line tool, which hands it the JSON it prints::

    python -m phyllo.plot spectrum IN.json OUT.png
    python -m phyllo.plot validation IN.json OUT.png
    python -m phyllo.plot gonio IN.json OUT.png
    python -m phyllo.plot interactions IN.json OUT.png
    python -m phyllo.plot figure5 IN.json OUT.png

(:func:`plot_validation` draws ``phyllo validate``'s comparison of a model with a
measured spectrum; :func:`plot_gonio` and :func:`plot_interactions` the paper's
Figures 7 and 8 from ``phyllo gonio`` and ``phyllo interactions``;
:func:`phyllo.figures.plot_figure5` the paper's Figure 5 for ``phyllo figures``.)

It writes the PNG OUT as the command line writes its files (a regular file through a
temporary file in the same directory and a rename; a named pipe or a device in
place); on bad input it prints one line on stderr and exits with status 2.

Each result's ``.plot()`` (:meth:`phyllo.Spectrum.plot`, ...) draws with the function
of this module for its kind, registered with :func:`phyllo._result.draw`.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from phyllo._errors import bad_input
from phyllo._result import draw
from phyllo._utils import (
    BAND_SE,
    OutputFile,
    checked,
    figure,
    key,
    need_matplotlib,
    numbers,
    plot_file,
    png_bytes,
)
from phyllo.figures import plot_figure5
from phyllo.goniophotometer import BDF
from phyllo.interactions import Interactions
from phyllo.spectrophotometer import Spectrum

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "BAND_SE",
    "KINDS",
    "LINESTYLES",
    "main",
    "plot_figure5",
    "plot_gonio",
    "plot_interactions",
    "plot_spectrum",
    "plot_validation",
]

#: Line style per side: the paper's Figure 6 draws the face solid, the back dashed.
LINESTYLES = {"adaxial": "-", "abaxial": "--"}

#: The kinds ``python -m phyllo.plot`` draws.
KINDS = ("spectrum", "validation", "gonio", "interactions", "figure5")

USAGE = f"usage: python -m phyllo.plot {{{','.join(KINDS)}}} IN.json OUT.png"


def plot_spectrum(
    spectrum: Spectrum,
    path: str | os.PathLike[str] | None = None,
    ax: Sequence[Axes] | None = None,
) -> Figure:
    """Reflectance and transmittance against wavelength (the paper's Figs. 5 and 6).

    Two panels, reflectance (left) and transmittance (right), against wavelength in
    nm; one curve per side facing the light (adaxial solid, abaxial dashed), each with
    a band of +-2 standard errors.

    Parameters
    ----------
    spectrum
        A :class:`~phyllo.Spectrum` (``Spectrum.from_json`` reads the CLI's JSON).
    path
        If given, save the figure there as a PNG (a ``.png`` path, checked before
        drawing; written as the command line writes its files). Without ``ax`` the
        figure is then made off-screen (Agg), leaving pyplot's state alone.
    ax
        Two matplotlib Axes ``(reflectance, transmittance)`` to draw into; default a
        new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    out = plot_file(path)
    need_matplotlib()
    if ax is None:
        fig, axes = figure(out is not None, 1, 2, (10.0, 4.0))
    else:
        axes = list(ax)
        if len(axes) != 2:
            raise bad_input(
                f"invalid ax: {len(axes)} axes (allowed: two, reflectance and transmittance)"
            )
        fig = axes[0].get_figure()
    quantities = (("reflectance", "Reflectance"), ("transmittance", "Transmittance"))
    for a, (name, label) in zip(axes, quantities):
        for s in spectrum:
            w = s.wavelength_nm
            v = getattr(s, name)
            se = getattr(s, f"{name}_se")
            (line,) = a.plot(w, v, LINESTYLES.get(s.side, "-"), label=s.side)
            a.fill_between(
                w,
                v - BAND_SE * se,
                v + BAND_SE * se,
                color=line.get_color(),
                alpha=0.25,
                linewidth=0,
            )
        a.set_xlabel("wavelength (nm)")
        a.set_ylabel(label)
        a.set_ylim(bottom=0.0)
        a.grid(True, alpha=0.3)
        a.legend(title="side facing the light", fontsize="small")
    axes[0].set_title(_title(spectrum), fontsize="small", loc="left")
    if out is not None:
        out.write(png_bytes(fig))
    return fig


def _title(spectrum: Spectrum) -> str:
    leaf = spectrum.leaf
    inst = spectrum.instrument
    parts = [str(leaf.get("model", "leaf"))]
    if "incidence_deg" in inst:
        parts.append(f"{inst.get('source', '')} source at {inst['incidence_deg']} deg")
    if "rays" in inst:
        parts.append(f"{inst['rays']:,} rays")
    return ", ".join(p for p in parts if p)


def plot_validation(
    data: Mapping[str, Any], path: str | os.PathLike[str] | None = None
) -> Figure:
    """Modelled against measured reflectance and transmittance (``phyllo validate``).

    Two panels, reflectance (left) and transmittance (right), against wavelength in
    nm: the measured spectrum in black, each model curve with a band of +-2 standard
    errors, and the boundaries of the spectral regions of the RMS table as dotted
    vertical lines.

    Parameters
    ----------
    data
        The object ``phyllo validate`` writes to ``abm-validation.json``: ``measured``
        (``label``, ``wavelength_nm``, ``reflectance``, ``transmittance``), ``models``
        (a list of the same with ``reflectance_se`` and ``transmittance_se``), and
        optionally ``title`` and ``regions`` (dicts with ``lo_nm`` and ``hi_nm``).
    path
        If given, save the figure there as a PNG (a ``.png`` path), off-screen.

    Returns
    -------
    matplotlib.figure.Figure
    """
    out = plot_file(path)
    need_matplotlib()
    data = checked(data, Mapping, "validation", "a JSON object")
    measured = checked(
        key(data, "measured", "validation"), Mapping, "measured", "an object"
    )
    models = checked(key(data, "models", "validation"), list, "models", "a list")
    fig, axes = figure(out is not None, 1, 2, (10.0, 4.5))
    quantities = (("reflectance", "Reflectance"), ("transmittance", "Transmittance"))
    w_meas = np.array(
        numbers(key(measured, "wavelength_nm", "measured"), "measured.wavelength_nm")
    )
    edges = sorted(
        {float(r[k]) for r in data.get("regions", []) for k in ("lo_nm", "hi_nm")}
    )
    for a, (name, label) in zip(axes, quantities):
        v = np.array(numbers(key(measured, name, "measured"), f"measured.{name}"))
        a.plot(
            w_meas,
            v,
            color="black",
            linewidth=1.0,
            label=str(measured.get("label", "measured")),
        )
        for i, m in enumerate(models):
            where = f"models[{i}]"
            m = checked(m, Mapping, where, "an object")
            w = np.array(
                numbers(key(m, "wavelength_nm", where), f"{where}.wavelength_nm")
            )
            y = np.array(numbers(key(m, name, where), f"{where}.{name}"))
            se = np.array(numbers(key(m, f"{name}_se", where), f"{where}.{name}_se"))
            (line,) = a.plot(w, y, linewidth=1.0, label=str(m.get("label", where)))
            a.fill_between(
                w,
                y - BAND_SE * se,
                y + BAND_SE * se,
                color=line.get_color(),
                alpha=0.25,
                linewidth=0,
            )
        for e in edges[1:-1]:
            a.axvline(e, color="grey", linestyle=":", linewidth=0.8)
        a.set_xlabel("wavelength (nm)")
        a.set_ylabel(label)
        a.set_ylim(bottom=0.0)
        a.grid(True, alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize="small")
    if "title" in data:
        axes[0].set_title(str(data["title"]), fontsize="small", loc="left")
    if out is not None:
        out.write(png_bytes(fig))
    return fig


def plot_gonio(
    bdf: BDF,
    path: str | os.PathLike[str] | None = None,
    ax: Sequence[Axes] | None = None,
) -> Figure:
    """BRDF (top) and BTDF (bottom) in the plane of incidence (the paper's Fig. 7).

    Two half-disc polar plots. The radius is the BDF in 1/sr at the centre of each
    polar band of the collector; the angle is measured from the normal on the
    illuminated side (BRDF, upper half) or on the other side (BTDF, lower half),
    to the left toward the source and to the right away from it (the mirror and the
    straight-through directions). One curve per row of ``bdf`` (usually one per
    incidence angle) with a band of +-2 standard errors, a dotted circle at its
    Lambertian level (the hemisphere's total over pi) and, on the BRDF, a thin ray
    marking the direction of the source.

    Parameters
    ----------
    bdf
        A :class:`~phyllo.BDF` (``BDF.from_json`` reads ``phyllo gonio``'s JSON).
    path
        If given, save the figure there as a PNG (a ``.png`` path), off-screen.
    ax
        Two matplotlib polar Axes ``(brdf, btdf)`` to draw into; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    out = plot_file(path)
    need_matplotlib()
    if ax is None:
        fig, axes = figure(
            out is not None, 2, 1, (7.5, 6.5), subplot_kw={"projection": "polar"}
        )
    else:
        axes = list(ax)
        if len(axes) != 2 or any(getattr(a, "name", "") != "polar" for a in axes):
            raise bad_input(
                f"invalid ax: {len(axes)} axes (allowed: two polar axes, BRDF and BTDF)"
            )
        fig = axes[0].get_figure()
    several_sides = len(set(bdf.side)) > 1
    several_wl = len(set(bdf.wavelength_nm.tolist())) > 1

    def label(r: int) -> str:
        parts = [f"{bdf.incidence_deg[r]:g} deg"]
        if several_sides:
            parts.append(bdf.side[r])
        if several_wl:
            parts.append(f"{bdf.wavelength_nm[r]:g} nm")
        return ", ".join(parts)

    for a, which, total, title in (
        (axes[0], "brdf", bdf.reflectance, "BRDF (1/sr), reflection hemisphere"),
        (axes[1], "btdf", bdf.transmittance, "BTDF (1/sr), transmission hemisphere"),
    ):
        angle, value, se = bdf.plane_of_incidence(which)
        t = np.radians(angle)
        if which == "brdf":
            a.set_theta_zero_location("N")
            a.set_theta_direction(-1)
        else:
            a.set_theta_zero_location("S")
            a.set_theta_direction(1)
        a.set_thetamin(-90)
        a.set_thetamax(90)
        top = float(np.nanmax(value + BAND_SE * se)) * 1.05 if value.size else 1.0
        circle = np.linspace(-np.pi / 2, np.pi / 2, 181)
        for r in range(len(bdf)):
            (line,) = a.plot(
                t, value[r], "-", marker=".", linewidth=1.2, label=label(r)
            )
            colour = line.get_color()
            a.fill_between(
                t,
                np.maximum(value[r] - BAND_SE * se[r], 0.0),
                value[r] + BAND_SE * se[r],
                color=colour,
                alpha=0.25,
                linewidth=0,
            )
            a.plot(
                circle,
                np.full_like(circle, total[r] / np.pi),
                ":",
                color=colour,
                linewidth=0.8,
            )
            if which == "brdf":
                inc = -np.radians(bdf.incidence_deg[r])
                a.plot(
                    [inc, inc], [0.0, top], "-", color=colour, linewidth=0.6, alpha=0.6
                )
        a.set_ylim(0.0, top)
        a.set_thetagrids(range(-90, 91, 30))
        from matplotlib.ticker import MaxNLocator

        a.yaxis.set_major_locator(MaxNLocator(4))
        a.tick_params(axis="y", labelsize="x-small")
        a.tick_params(axis="x", labelsize="small")
        a.set_title(title, fontsize="small")
        a.grid(True, alpha=0.3)
    axes[0].legend(
        title="incidence", fontsize="small", loc="upper left", bbox_to_anchor=(1.0, 1.0)
    )
    inst = bdf.instrument
    axes[1].text(
        0.0,
        -0.08,
        f"{bdf.leaf.get('model', 'leaf')}, {inst.get('source', '')} source, "
        f"{inst.get('rays', 0):,} rays per curve; left: toward the source, "
        "right: away from it; dotted: Lambertian level",
        transform=axes[1].transAxes,
        fontsize="x-small",
    )
    if out is not None:
        out.write(png_bytes(fig))
    return fig


def plot_interactions(
    inter: Interactions,
    path: str | os.PathLike[str] | None = None,
    ax: Sequence[Axes] | None = None,
) -> Figure:
    """Interface visits per ray (the paper's Fig. 8).

    Panel (a): the share of rays against the number of interactions, every bin
    0..max_events, log scale; (b): a zoom on the frequent counts (the bins holding
    95% of the rays), linear; with several wavelengths, (c): the mean number of
    interactions per ray against wavelength, +-2 standard errors. With more than
    eight rows, (a) and (b) draw eight of them, evenly spread.

    Parameters
    ----------
    inter
        An :class:`~phyllo.Interactions` (``Interactions.from_json`` reads the CLI's).
    path
        If given, save the figure there as a PNG (a ``.png`` path), off-screen.
    ax
        Two or three matplotlib Axes to draw into (three when there are several
        wavelengths); default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    out = plot_file(path)
    need_matplotlib()
    several = len(set(inter.wavelength_nm.tolist())) > 1
    n_axes = 3 if several else 2
    if ax is None:
        fig, axes = figure(out is not None, 1, n_axes, (4.2 * n_axes, 4.0))
        axes = list(axes)
    else:
        axes = list(ax)
        if len(axes) != n_axes:
            raise bad_input(
                f"invalid ax: {len(axes)} axes (allowed: {n_axes}, one per panel)"
            )
        fig = axes[0].get_figure()
    share = inter.share
    events = inter.events
    rows = list(range(len(inter)))
    if len(rows) > 8:
        rows = sorted(
            set(np.linspace(0, len(inter) - 1, 8).round().astype(int).tolist())
        )
    cum = np.cumsum(share, axis=1)
    zoom = int(max(np.argmax(c >= 0.95) if c[-1] >= 0.95 else len(c) - 1 for c in cum))
    zoom = max(zoom, 3)
    sides = set(inter.side)
    for r in rows:
        label = f"{inter.wavelength_nm[r]:g} nm"
        if len(sides) > 1:
            label += f", {inter.side[r]}"
        style = LINESTYLES.get(inter.side[r], "-")
        # Empty bins (log scale): left out, not drawn at minus infinity.
        masked = np.where(share[r] > 0, share[r], np.nan)
        (line,) = axes[0].plot(
            events, masked, style, marker=".", linewidth=0.8, label=label
        )
        axes[1].plot(
            events[: zoom + 1],
            share[r, : zoom + 1],
            style,
            marker="o",
            markersize=3,
            linewidth=0.8,
            color=line.get_color(),
            label=label,
        )
    axes[0].set_yscale("log")
    axes[0].set_xlim(0, inter.max_events)
    axes[0].set_title("(a) all counts", fontsize="small", loc="left")
    axes[1].set_xlim(0, zoom)
    axes[1].set_ylim(bottom=0.0)
    axes[1].set_title("(b) zoom on the frequent counts", fontsize="small", loc="left")
    for a in axes[:2]:
        a.set_xlabel("interactions per ray (interface visits)")
        a.set_ylabel("share of rays")
        a.grid(True, alpha=0.3)
    axes[0].legend(fontsize="x-small")
    if several:
        a = axes[2]
        for side in dict.fromkeys(inter.side):
            idx = [k for k, s in enumerate(inter.side) if s == side]
            w = inter.wavelength_nm[idx]
            m = inter.mean[idx]
            se = inter.mean_se[idx]
            (line,) = a.plot(w, m, LINESTYLES.get(side, "-"), label=side)
            a.fill_between(
                w,
                m - BAND_SE * se,
                m + BAND_SE * se,
                color=line.get_color(),
                alpha=0.25,
                linewidth=0,
            )
        a.set_xlabel("wavelength (nm)")
        a.set_ylabel("mean interactions per ray")
        a.set_ylim(bottom=0.0)
        a.set_title("(c) mean per wavelength", fontsize="small", loc="left")
        a.grid(True, alpha=0.3)
        a.legend(title="side facing the light", fontsize="small")
    inst = inter.instrument
    fig.suptitle(
        f"{inter.leaf.get('model', 'leaf')}: interactions per ray, "
        f"{inst.get('rays', 0):,} rays per wavelength",
        fontsize="small",
    )
    if out is not None:
        out.write(png_bytes(fig))
    return fig


# What each result's ``.plot()`` draws.
draw.register(Spectrum, plot_spectrum)
draw.register(BDF, plot_gonio)
draw.register(Interactions, plot_interactions)


def _fail(path: str, why: object) -> int:
    msg = " ".join(str(why).split())
    print(f"phyllo.plot: {path}: {msg}", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m phyllo.plot KIND IN.json OUT.png``; returns the exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 3 or args[0] not in KINDS:
        print(USAGE, file=sys.stderr)
        return 2
    kind, src, out = args
    try:
        OutputFile("OUT", out, ".png")
    except ValueError as e:
        return _fail(out, e)
    readers = {"spectrum": Spectrum, "gonio": BDF, "interactions": Interactions}
    try:
        with open(src, encoding="utf-8") as f:
            obj = json.load(f)
        if kind in readers:
            obj = readers[kind].from_json(obj)
    except (OSError, ValueError) as e:
        # json.JSONDecodeError is a ValueError that names the line and column.
        return _fail(src, e)
    drawers = {
        "spectrum": plot_spectrum,
        "gonio": plot_gonio,
        "interactions": plot_interactions,
        "figure5": plot_figure5,
        "validation": plot_validation,
    }
    try:
        drawers[kind](obj, path=out)
    except (OSError, ValueError, ImportError) as e:
        return _fail(out, e)
    return 0
