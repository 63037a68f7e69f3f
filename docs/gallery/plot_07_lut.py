"""
A look-up table of band values
==============================

A small look-up table: the ABM-B soybean leaf ``soybean-0219``'s exact reflectance
(no rays) for chlorophyll contents from about 4 to 85 ug/cm^2, 400-900 nm, as an
xarray ``DataArray`` chunked with Dask, reduced lazily to Sentinel-2A's visible and
red-edge bands by :func:`phyllo.bands`. The red band (B4) saturates early, near 30 ug/cm^2,
while the red edge (B5) goes on falling with chlorophyll, so their ratio rises to a
peak where the red saturates and falls beyond it.
"""

import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

import phyllo

leaf = phyllo.Leaf.preset("soybean-0219")
p = leaf.to_dict()
# Content per leaf area, ug/cm^2: concentration (g/cm^3 of mesophyll) x its
# thickness (cm) x 10^6.
mesophyll_cm = p["thickness_m"] * p["mesophyll_fraction"] * 100.0
scales = np.linspace(0.1, 2.0, 12)
content = (
    (p["chlorophyll_a_g_cm3"] + p["chlorophyll_b_g_cm3"]) * scales * mesophyll_cm * 1e6
)

wavelengths = np.arange(400.0, 901.0, 2.0)
reflectance = np.stack(
    [
        phyllo.spectrum(
            leaf.replace(
                chlorophyll_a_g_cm3=p["chlorophyll_a_g_cm3"] * s,
                chlorophyll_b_g_cm3=p["chlorophyll_b_g_cm3"] * s,
            ),
            wavelengths_nm=wavelengths,
            estimator="exact",
        )["adaxial"].reflectance
        for s in scales
    ]
)
lut = xr.DataArray(
    reflectance,
    dims=("chlorophyll_ug_cm2", "wavelength_nm"),
    coords={"chlorophyll_ug_cm2": content, "wavelength_nm": wavelengths},
    name="reflectance",
).chunk({"chlorophyll_ug_cm2": 4})

values = phyllo.bands(lut, "sentinel2a", names="B2,B3,B4,B5").compute()
print(values)

fig, (ax, ax_ratio) = plt.subplots(1, 2, figsize=(10, 4))
for band in values["band"].values:
    ax.plot(content, values.sel(band=band), "o-", label=str(band))
ax.set_xlabel("chlorophyll a+b, ug/cm^2")
ax.set_ylabel("band reflectance")
ax.legend()
ax_ratio.plot(content, values.sel(band="B5") / values.sel(band="B4"), "o-")
ax_ratio.set_xlabel("chlorophyll a+b, ug/cm^2")
ax_ratio.set_ylabel("B5 / B4")
fig.tight_layout()
plt.show()
