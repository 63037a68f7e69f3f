"""Figures of phyllo's results (needs matplotlib: ``pip install 'phyllo[plot]'``).

:func:`plot_spectrum` draws the paper's Figures 5 and 6. The module also runs for the
``phyllo`` command-line tool, which hands it the JSON it prints::

    python -m phyllo.plot spectrum IN.json OUT.png

It writes OUT (PNG, or any format matplotlib knows by OUT's suffix) through a
temporary file in the same directory and a rename; on bad input it prints one line
on stderr and exits with status 2.
"""

from __future__ import annotations

import io
import json
import os
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

from phyllo.spectrophotometer import Spectrum, write_atomic

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: Line style per side: the paper's Figure 6 draws the face solid, the back dashed.
LINESTYLES = {"adaxial": "-", "abaxial": "--"}

#: Half-width of the shaded bands, in standard errors (about 95%).
BAND_SE = 2.0

USAGE = "usage: python -m phyllo.plot spectrum IN.json OUT.png"


def _matplotlib() -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise ImportError(
            "plotting needs matplotlib: pip install matplotlib "
            "(or pip install 'phyllo[plot]')"
        ) from None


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
        If given, save the figure there (format from the suffix, PNG by default)
        through a temporary file and a rename. Without ``ax`` the figure is then made
        off-screen (Agg), leaving pyplot's state alone.
    ax
        Two matplotlib Axes ``(reflectance, transmittance)`` to draw into; default a
        new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    _matplotlib()
    if ax is None:
        if path is None:
            import matplotlib.pyplot as plt

            fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.0), layout="constrained")
        else:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(10.0, 4.0), layout="constrained")
            axes = fig.subplots(1, 2)
    else:
        axes = list(ax)
        if len(axes) != 2:
            raise ValueError(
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
    if path is not None:
        buf = io.BytesIO()
        suffix = os.path.splitext(os.fspath(path))[1].lstrip(".").lower() or "png"
        fig.savefig(buf, format=suffix, dpi=150)
        write_atomic(path, buf.getvalue())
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


def _fail(path: str, why: object) -> int:
    msg = " ".join(str(why).split())
    print(f"phyllo.plot: {path}: {msg}", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m phyllo.plot spectrum IN.json OUT.png``; returns the exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 3 or args[0] != "spectrum":
        print(USAGE, file=sys.stderr)
        return 2
    _, src, out = args
    try:
        with open(src, encoding="utf-8") as f:
            obj = json.load(f)
        spectrum = Spectrum.from_json(obj)
    except (OSError, ValueError) as e:
        # json.JSONDecodeError is a ValueError that names the line and column.
        return _fail(src, e)
    out_dir = os.path.dirname(out) or "."
    if not os.path.isdir(out_dir):
        return _fail(out, f"directory {out_dir} does not exist")
    try:
        plot_spectrum(spectrum, path=out)
    except (OSError, ValueError, ImportError) as e:
        return _fail(out, e)
    return 0


if __name__ == "__main__":
    sys.exit(main())
