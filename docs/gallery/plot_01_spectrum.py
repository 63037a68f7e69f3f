"""
A leaf's spectrum
=================

The soybean leaf of Baranoski & Rokne (1997), Table 1, measured by the virtual
spectrophotometer with an integrating sphere: the paper's 8-mm disk emitter at 8
degrees, 400-700 nm. The white estimator walks each ray once for every wavelength;
20,000 rays per value keep this example fast (the paper's precision, +-0.001 at 95%,
is ``tolerance=0.001``: up to 960,400 rays). The exact estimator (no rays) is drawn
on top.
"""

import matplotlib.pyplot as plt

import phyllo

leaf = phyllo.Leaf.preset("soybean-1997")
spec = phyllo.spectrum(leaf, wavelengths_nm=range(400, 701, 5), rays=20_000, seed=1)
exact = phyllo.spectrum(leaf, wavelengths_nm=range(400, 701, 5), estimator="exact")

fig = spec.plot()
reflectance_ax, transmittance_ax = fig.axes[:2]
reflectance_ax.plot(
    exact["adaxial"].wavelength_nm, exact["adaxial"].reflectance, "k:", label="exact"
)
transmittance_ax.plot(
    exact["adaxial"].wavelength_nm, exact["adaxial"].transmittance, "k:", label="exact"
)
reflectance_ax.legend()
plt.show()

# %%
# The values are numpy arrays with their standard errors; the green peak:
side = spec["adaxial"]
i = int(side.wavelength_nm.searchsorted(550.0))
print(
    f"R(550 nm) = {side.reflectance[i]:.4f} +- {side.reflectance_se[i]:.4f}, "
    f"exact {exact['adaxial'].reflectance[i]:.4f}"
)
