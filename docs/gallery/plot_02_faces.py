"""
Both faces of a leaf
====================

The paper's Figure 6: the same soybean leaf with its face (adaxial side) and its back
(abaxial side) toward the light. Light entering from the back meets the spongy,
air-filled side first and is scattered back more: the back reflects more than the
face in the visible, and transmits a little more too.
"""

import matplotlib.pyplot as plt

import phyllo

leaf = phyllo.Leaf.preset("soybean-1997")
spec = phyllo.spectrum(
    leaf, side="both", wavelengths_nm=range(400, 701, 10), rays=20_000, seed=2
)
spec.plot()
plt.show()

# %%
# The differences, back minus face, with their standard errors:
face, back = spec["adaxial"], spec["abaxial"]
dr = back.reflectance - face.reflectance
dt = back.transmittance - face.transmittance
print(f"reflectance: back - face from {dr.min():+.3f} to {dr.max():+.3f}")
print(f"transmittance: back - face from {dt.min():+.3f} to {dt.max():+.3f}")
