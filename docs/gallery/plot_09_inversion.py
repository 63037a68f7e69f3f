"""
Inversion: what is in a measured leaf
=====================================

The LOPEX93 soybean leaf's measured reflectance and transmittance (adaxial, 400-2500
nm) fitted with ABM-B by :func:`phyllo.invert`: the exact solver as the forward
model, a coarse look-up table for the start, then bounded least squares. The fit
returns the leaf, one standard deviation per free parameter, and the per-area
contents in PROSPECT's units. Here it is fitted every 10 nm to keep the example
quick; ``phyllo invert --model abmb --measured FILE`` does the same from the shell.
"""

import matplotlib.pyplot as plt
import numpy as np

import phyllo
from phyllo.measured import lopex

measured = lopex("soybean")
fit = phyllo.invert(
    measured,
    model="abmb",
    wavelengths_nm=np.arange(400.0, 2501.0, 10.0),
)
print(fit)
for key, value in fit.derived.items():
    print(f"{key}: {value:.4g}")

w = np.asarray(fit.measured.wavelength_nm)
fig, (ax, res) = plt.subplots(
    2, 1, figsize=(7, 5), sharex=True, gridspec_kw={"height_ratios": [3, 1]}
)
ax.plot(w, fit.measured.reflectance, color="0.5", label="measured R")
ax.plot(w, fit.reflectance, color="#1a7f37", label="fitted R")
ax.plot(
    w, 1 - np.asarray(fit.measured.transmittance), color="0.7", label="measured 1 - T"
)
ax.plot(w, 1 - np.asarray(fit.transmittance), color="#1f5fbf", label="fitted 1 - T")
ax.set_ylabel("R, 1 - T")
ax.legend(ncol=2, fontsize="small")
ax.set_title(f"LOPEX93 soybean fitted with ABM-B (RMS R {fit.rms['reflectance']:.4f})")
res.axhline(0, color="0.8")
res.plot(w, np.asarray(fit.reflectance) - fit.measured.reflectance, color="#1a7f37")
res.plot(w, np.asarray(fit.transmittance) - fit.measured.transmittance, color="#1f5fbf")
res.set_xlabel("wavelength (nm)")
res.set_ylabel("fit - measured")
fig.tight_layout()
plt.show()
