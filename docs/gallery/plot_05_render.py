"""
A render with Mitsuba 3
=======================

The soybean leaf as a Mitsuba 3 BSDF (``phyllo_leaf``): three trifoliate leaves under
a sun-like emitter and a dim sky, some leaflets front-lit (the camera sees their
reflectance), some back-lit (their transmittance). This is ``phyllo render`` at 160 x
120 pixels and 4 samples per pixel; the README's picture is 480 x 320 at 256.

It renders with Mitsuba's LLVM variant where that works here, else with
``scalar_spectral`` (slower); without Mitsuba it says so and draws nothing.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

try:
    import mitsuba  # noqa: F401

    import phyllo.mitsuba
    import phyllo.render
except ImportError as e:  # the gallery's only optional example
    print(f"Mitsuba is not installed ({e}): pip install 'phyllo[mitsuba]'")
else:
    variant = (
        "llvm_ad_spectral" if phyllo.mitsuba.llvm_available() else "scalar_spectral"
    )
    with tempfile.TemporaryDirectory() as out:
        png = phyllo.render.render(
            "soybean-1997",
            Path(out, "leaves.png"),
            spp=4,
            resolution_px=(160, 120),
            variant=variant,
            seed=5,
        )
        image = plt.imread(png)
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    ax.imshow(image)
    ax.set_axis_off()
    ax.set_title(f"soybean-1997, {variant}, 4 spp")
    plt.show()
