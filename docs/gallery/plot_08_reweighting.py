"""
Walk once, re-weight for any pigment content
============================================

:func:`phyllo.walk` keeps the white estimator's walks as a histogram of path lengths
through the mesophyll (a :class:`phyllo.PathSet`); any chlorophyll content is then a
re-weighting of the same walks, milliseconds a spectrum, with no new rays.
"""

import matplotlib.pyplot as plt

import phyllo

leaf = phyllo.Leaf.preset("soybean-1997")
paths = phyllo.walk(leaf, rays=100_000, seed=8)

fig, (ax_r, ax_t) = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
for c in (10.0, 20.0, 43.62, 80.0):
    spec = paths.spectrum(range(400, 701, 2), chlorophyll_ug_cm2=c)["adaxial"]
    ax_r.plot(spec.wavelength_nm, spec.reflectance, label=f"{c:g} ug/cm^2")
    ax_t.plot(spec.wavelength_nm, spec.transmittance)
ax_r.set_ylabel("reflectance")
ax_t.set_ylabel("transmittance")
for ax in (ax_r, ax_t):
    ax.set_xlabel("wavelength, nm")
ax_r.legend(title="chlorophyll a+b")
fig.tight_layout()
plt.show()
