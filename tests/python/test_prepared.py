"""phyllo.prepare: the exact solver's geometry once, many absorptions on it."""

import numpy as np
import pytest

import phyllo


def test_prepared_spectra_equal_fresh_exact_solves():
    leaf = phyllo.Leaf.preset("soybean-0219")
    wl = [450.0, 550.0, 680.0, 1450.0]
    prepared = phyllo.prepare(leaf, side="both", wavelengths_nm=wl)
    assert prepared.sides == ("adaxial", "abaxial")
    assert prepared.grid == 32
    changed = [
        leaf.replace(chlorophyll_a_g_cm3=0.002, thickness_m=2.4e-4),
        leaf.replace(carotenoids_g_cm3=0.0005, protein_g_cm3=0.05),
    ]
    batch = prepared.spectra(changed)
    assert batch["reflectance"].shape == (2, 2, 4)
    for i, other in enumerate(changed):
        fresh = phyllo.spectrum(
            other, side="both", wavelengths_nm=wl, estimator="exact"
        )
        one = prepared.spectrum(other)
        for j, side in enumerate(("adaxial", "abaxial")):
            # Bit for bit: the same operators, the same elimination order.
            assert np.array_equal(one[side].reflectance, fresh[side].reflectance)
            assert np.array_equal(one[side].transmittance, fresh[side].transmittance)
            assert np.array_equal(batch["reflectance"][i, j], fresh[side].reflectance)
            assert np.array_equal(
                batch["transmittance_se"][i, j], fresh[side].transmittance_se
            )


def test_a_change_of_geometry_is_refused():
    leaf = phyllo.Leaf.preset("soybean-0219")
    prepared = phyllo.prepare(leaf, wavelengths_nm=[550.0])
    with pytest.raises(ValueError, match="prepared geometry"):
        prepared.spectrum(cuticle_undulations=3.0)
    with pytest.raises(ValueError, match="grid"):
        phyllo.prepare(leaf, wavelengths_nm=[550.0], grid=10)
