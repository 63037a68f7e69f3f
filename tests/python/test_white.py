"""The white estimator, adaptive precision and path sets from Python (spec 4.2)."""

import numpy as np
import pytest

import phyllo


def _z(a, b):
    return (a.reflectance - b.reflectance) / np.hypot(
        a.reflectance_se, b.reflectance_se
    ), (a.transmittance - b.transmittance) / np.hypot(
        a.transmittance_se, b.transmittance_se
    )


def test_white_is_the_default_for_abm97_and_agrees_with_analog(soybean):
    wl = np.arange(400.0, 701.0, 25.0)
    w = phyllo.spectrum(soybean, wavelengths_nm=wl, rays=60_000, seed=1)
    a = phyllo.spectrum(
        soybean, wavelengths_nm=wl, rays=60_000, seed=2, estimator="analog"
    )
    assert w.instrument["estimator"] == "white"
    assert w.instrument["roulette"] is True
    for z in _z(w["adaxial"], a["adaxial"]):
        assert np.all(np.abs(z) < 4), z
    # Path reuse is never noisier than the analog estimator (weights lie in [0, 1]).
    s = w["adaxial"]
    bound = np.sqrt(s.reflectance * (1 - s.reflectance) / (60_000 - 1))
    assert np.all(s.reflectance_se <= bound * (1 + 1e-12))


def test_adaptive_precision_reports_the_rays_it_used(soybean):
    s = phyllo.spectrum(soybean, wavelengths_nm=[450.0, 550.0], tolerance=0.004)
    side = s["adaxial"]
    cap = phyllo.rays_for_tolerance(0.004)
    assert side.rays is not None and side.rays.dtype == np.int64
    assert np.all(side.rays <= cap)
    worst = np.maximum.reduce(
        [side.reflectance_se, side.transmittance_se, side.absorptance_se]
    )
    assert np.all((1.96 * worst < 0.004) | (side.rays == cap))
    assert s.to_json()["results"][0]["rays"] == side.rays.tolist()


def test_unknown_estimator_is_a_value_error(soybean):
    with pytest.raises(ValueError, match="estimator"):
        phyllo.spectrum(soybean, wavelengths_nm=550.0, rays=10, estimator="fast")


def test_white_on_a_leaf_it_cannot_serve_names_the_estimators_that_can():
    """ABM-B's indices vary with wavelength: the refusal names both estimators that
    do take the leaf (the walk and the exact solver), and why."""
    leaf = phyllo.Leaf.preset("soybean-0219")
    with pytest.raises(phyllo.InvalidParameter) as e:
        phyllo.spectrum(leaf, wavelengths_nm=[550.0, 600.0], estimator="white")
    assert (e.value.field, e.value.value) == ("estimator", "white")
    assert e.value.allowed.startswith("analog or exact for this leaf: the abmb model")
    phyllo.spectrum(leaf, wavelengths_nm=[550.0, 600.0], estimator="analog", rays=1000)
    phyllo.spectrum(leaf, wavelengths_nm=[550.0, 600.0], estimator="exact")


def test_a_path_set_reweights_to_a_new_chlorophyll_content(soybean):
    wl = np.arange(400.0, 701.0, 30.0)
    paths = phyllo.walk(soybean, side="both", rays=80_000, seed=3)
    assert paths.sides == ("adaxial", "abaxial") and paths.rays == 80_000
    re = paths.spectrum(wl, chlorophyll_ug_cm2=25.0)
    fresh = phyllo.spectrum(
        soybean.replace(chlorophyll_ug_cm2=25.0),
        side="both",
        wavelengths_nm=wl,
        rays=80_000,
        seed=4,
        estimator="analog",
    )
    assert re.leaf["chlorophyll_ug_cm2"] == 25.0
    for side in ("adaxial", "abaxial"):
        for z in _z(re[side], fresh[side]):
            assert np.all(np.abs(z) < 4), (side, z)
    # The walked leaf itself, and its default grid.
    assert len(paths.spectrum()["adaxial"]) == len(soybean.default_wavelengths_nm())


def test_a_path_set_refuses_a_change_of_geometry(soybean):
    paths = phyllo.walk(soybean, rays=1_000)
    with pytest.raises(ValueError, match="walk again"):
        paths.spectrum([550.0], eta_m=1.5)
    with pytest.raises(ValueError, match="wavelength"):
        paths.spectrum([300.0])
