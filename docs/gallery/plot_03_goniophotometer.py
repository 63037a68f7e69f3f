"""
The paper's Figure 7: BRDF and BTDF
===================================

The virtual goniophotometer: a collimated beam at 15, 30 and 45 degrees, 550 nm, a
collector sphere of 20 x 40 patches; the curves are the patches in the plane of
incidence. The BRDF has a peak near the mirror direction that grows with the angle of
incidence; the BTDF is close to Lambertian. The paper uses 10^7 rays per incidence
(about 4 s for the three on 2 cores); 10^6 here.
"""

import matplotlib.pyplot as plt

import phyllo

leaf = phyllo.Leaf.preset("soybean-1997")
bdf = phyllo.goniophotometer(
    leaf, wavelength_nm=550.0, incidence_deg=(15, 30, 45), rays=1_000_000, seed=3
)
bdf.plot()
plt.show()

# %%
# The patches of a hemisphere add up to the reflectance and the transmittance:
for k, incidence in enumerate(bdf.incidence_deg):
    print(
        f"{incidence:4.0f} deg: R = {bdf.reflectance[k]:.4f}, T = {bdf.transmittance[k]:.4f}"
    )
