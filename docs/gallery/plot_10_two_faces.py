"""
Both faces of a measured leaf
=============================

A Betula ermanii leaf measured on both faces (JaLTER ERDP-2013-02: Noda, Motohka,
Murakami, Muraoka & Nasahara 2013, Ecological Research 28:893; integrating sphere,
400-2045 nm every 5 nm), fitted as one leaf to both faces at once by
:func:`phyllo.invert` with ABM-B and with phyllo's ``dorsiventral`` extension, beside
PROSPECT-D fitted to each face on its own (``prosail.run_prospect``, as
``phyllo compare`` runs it). ABM-B keeps every absorber above its spongy air
spaces, so light entering through the abaxial face is sent back before it meets a
pigment: its abaxial reflectance stays flat and high in the visible. The
dorsiventral leaf shares pigments, water and dry matter between the palisade and
the spongy tissue and follows the abaxial face's chlorophyll shape.

The data are read from ``shared/data/jalter`` beside the checkout (they are not
part of the package; see their README for the terms of use). Where that folder is
absent, a dorsiventral leaf's own exact spectra stand in for the measurement, and
the title says so. Fitted every 10 nm to keep the example quick; ``phyllo compare
--measured DIR`` fits a whole folder the same way at every wavelength.
"""

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import phyllo
from phyllo.measured import measured_faces, read_measured_faces

LEAF = "Betula_leaf_first_2010_0802_1.csv"


def _jalter() -> Path | None:
    """The JaLTER folder beside the checkout (docs/gallery is two levels down)."""
    here = Path(globals().get("__file__", "plot_10_two_faces.py")).resolve().parent
    for root in (here, Path.cwd()):
        for up in root.parents:
            path = up / "shared" / "data" / "jalter"
            if (path / LEAF).is_file():
                return path
    return None


folder = _jalter()
if folder is not None:
    faces = read_measured_faces(folder / LEAF)
    title = f"JaLTER {LEAF.removesuffix('.csv')}"
else:
    truth = phyllo.Leaf.preset("soybean-0219-dorsiventral").replace(
        palisade_pigment_fraction=0.6
    )
    w_all = np.arange(400.0, 2046.0, 5.0)
    s = phyllo.spectrum(truth, side="both", wavelengths_nm=w_all, estimator="exact")
    faces = measured_faces(
        {
            side: phyllo.measured.measured_spectrum(
                w_all, s[side].reflectance, s[side].transmittance, side=side
            )
            for side in ("adaxial", "abaxial")
        }
    )
    title = "a synthetic leaf (shared/data/jalter not found)"

w = faces.wavelength_nm[::2]
fits = {
    model: phyllo.invert(faces, model=model, wavelengths_nm=w)
    for model in ("abmb", "dorsiventral")
}
for model, fit in fits.items():
    print(
        model,
        {s: {k: round(v, 4) for k, v in q.items()} for s, q in fit.rms_sides.items()},
    )

prospect = None
try:
    from phyllo.compare import prospect_fit

    prospect = {f.side: prospect_fit(f.select(w)) for f in faces.faces}
except ImportError as e:  # prosail is optional
    print(f"PROSPECT-D left out: {e}")

colours = {"abmb": "#b35806", "dorsiventral": "#1a7f37", "PROSPECT-D": "#5e3c99"}
fig, axes = plt.subplots(2, 2, figsize=(9, 6), sharex=True, sharey="row")
for col, side in enumerate(("adaxial", "abaxial")):
    face = faces.select(w).face(side)
    for row, (q, label) in enumerate((("reflectance", "R"), ("transmittance", "T"))):
        ax = axes[row, col]
        ax.plot(w, getattr(face, q), color="0.4", lw=2.5, label="measured")
        for model, fit in fits.items():
            fitted = (
                fit.face_reflectance if q == "reflectance" else fit.face_transmittance
            )[side]
            rms = fit.rms_sides[side][q]
            ax.plot(
                w,
                fitted,
                color=colours[model],
                lw=1.2,
                label=f"{model}, both faces ({rms:.3f})",
            )
        if prospect is not None:
            p = prospect[side][q]
            rms = float(np.sqrt(np.mean((p - getattr(face, q)) ** 2)))
            ax.plot(
                w,
                p,
                color=colours["PROSPECT-D"],
                lw=1.2,
                ls="--",
                label=f"PROSPECT-D, this face ({rms:.3f})",
            )
        ax.set_title(f"{side} {label}")
        ax.legend(fontsize="x-small")
        if col == 0:
            ax.set_ylabel(label)
for ax in axes[1]:
    ax.set_xlabel("wavelength, nm")
fig.suptitle(f"Both faces of {title} (RMS in brackets)")
fig.tight_layout()
plt.show()
