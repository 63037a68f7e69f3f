"""
A canopy seen by Sentinel-2
===========================

The ABM-B soybean leaf ``soybean-0219`` in a canopy: :func:`phyllo.sail` hands the
leaf's exact reflectance and transmittance (no rays) on 4SAIL's 1-nm grid to
``prosail.run_sail`` (leaf area index 3, a dry soil, the sun 30 degrees from the
zenith, looking down), and :func:`phyllo.bands` weights the canopy's reflectance by
the measured spectral responses of Sentinel-2A's MSI.
"""

import matplotlib.pyplot as plt

import phyllo

leaf = phyllo.Leaf.preset("soybean-0219")
canopy = phyllo.sail(leaf, lai=3.0, factor="SDR,BHR")
b = phyllo.bands(canopy, "sentinel2a")
canopy.plot(bands=b)
plt.show()

# %%
# One value per band:
for name, centre, value in zip(b.names, b.centre_nm, b["SDR"]):
    print(f"{name:>4} {centre:7.1f} nm  {value:.4f}")
