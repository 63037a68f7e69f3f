"""phyllo.Bsdf: the leaf as a renderer's BSDF, from Python.

The physics of the sampler and the table is tested in the core
(``crates/phyllo-core/tests/bsdf.rs``); here: the batch API's shapes, conventions and
errors, reproducibility, the table's round trip, and a white-furnace check through
Python against the spectrophotometer (within 4 standard errors).
"""

import numpy as np
import pytest

import phyllo


@pytest.fixture(scope="module")
def soybean_bsdf():
    leaf = phyllo.Leaf.preset("soybean-1997")
    return phyllo.Bsdf(
        leaf,
        wavelengths_nm=[450.0, 550.0, 650.0],
        incidence_deg=[0.0, 30.0, 60.0, 89.0],
        rays=20_000,
        seed=2,
    )


def direction(incidence_deg: float, azimuth_deg: float = 0.0, side: int = 1):
    t, p = np.radians(incidence_deg), np.radians(azimuth_deg)
    return np.array([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), side * np.cos(t)])


def test_sample_shapes_and_conventions(soybean_bsdf):
    n = 20_000
    wi = np.tile(direction(30.0), (n, 1))
    s = soybean_bsdf.sample(wi, [450.0, 550.0, 650.0, 700.0], seed=1)
    assert s.wo.shape == (n, 3) and s.weight.shape == (n, 4)
    assert s.is_transmission.dtype == np.bool_ and s.absorbed.shape == (n,)
    alive = ~s.absorbed
    # Unit exit directions, on the side the flag says.
    assert np.allclose(np.linalg.norm(s.wo[alive], axis=1), 1.0)
    assert np.all((s.wo[alive, 2] < 0) == s.is_transmission[alive])
    assert np.all(s.weight[s.absorbed] == 0.0)
    # Light on the abaxial side: transmitted exits go up.
    s = soybean_bsdf.sample(-wi, [550.0], seed=1)
    alive = ~s.absorbed
    assert np.all((s.wo[alive, 2] > 0) == s.is_transmission[alive])
    # Per-query wavelengths.
    lam = np.linspace(400.0, 700.0, 2 * n).reshape(n, 2)
    assert soybean_bsdf.sample(wi, lam).weight.shape == (n, 2)


def test_sample_weights_average_to_the_spectrophotometer():
    leaf = phyllo.Leaf.preset("soybean-1997")
    bsdf = phyllo.Bsdf(leaf)
    n = 300_000
    for side, sign in (("adaxial", 1), ("abaxial", -1)):
        wi = np.tile(direction(45.0, 20.0, sign), (n, 1))
        s = bsdf.sample(wi, [480.0, 560.0], seed=3)
        exact = phyllo.spectrum(
            leaf,
            side=side,
            wavelengths_nm=[480.0, 560.0],
            incidence_deg=45.0,
            source="collimated",
            estimator="exact",
        )[side]
        for j in range(2):
            for flag, target, target_se in (
                (False, exact.reflectance[j], exact.reflectance_se[j]),
                (True, exact.transmittance[j], exact.transmittance_se[j]),
            ):
                x = np.where(
                    (s.is_transmission == flag) & ~s.absorbed, s.weight[:, j], 0.0
                )
                se = x.std(ddof=1) / np.sqrt(n)
                z = (x.mean() - target) / np.hypot(se, target_se)
                assert abs(z) < 4.0, (side, j, flag, x.mean(), target, z)


def test_same_seed_same_samples_whatever_the_threads_and_keys(soybean_bsdf):
    n = 10_000
    rng = np.random.default_rng(0)
    wi = rng.normal(size=(n, 3))
    wi /= np.linalg.norm(wi, axis=1)[:, None]
    a = soybean_bsdf.sample(wi, [500.0, 600.0], seed=9, threads=1)
    b = soybean_bsdf.sample(wi, [500.0, 600.0], seed=9, threads=2)
    c = soybean_bsdf.sample(
        wi, [500.0, 600.0], seed=9, keys=np.arange(n, dtype=np.uint64)
    )
    for f in ("wo", "weight", "is_transmission", "absorbed"):
        assert np.array_equal(getattr(a, f), getattr(b, f))
        assert np.array_equal(getattr(a, f), getattr(c, f))
    d = soybean_bsdf.sample(wi, [500.0, 600.0], seed=10)
    assert not np.array_equal(a.wo, d.wo)


def test_table_pdf_and_eval_integrate_as_documented(soybean_bsdf):
    t = soybean_bsdf.table
    assert t.shape == (2, 4, 9, 36, 3)
    omega = t.solid_angle_sr()
    proj = t.projected_solid_angle_sr()
    assert np.isclose(omega.sum(), 2 * np.pi) and np.isclose(proj.sum(), np.pi)
    total = ((t.pdf_reflect + t.pdf_transmit) * omega).sum(axis=(2, 3))
    assert np.allclose(total, 1.0, rtol=0, atol=1e-12)
    weights = t.integration_weights_sr()
    assert np.isclose(weights.sum(), np.pi)
    r = (t.brdf * weights[None, None, :, :, None]).sum(axis=(2, 3))
    assert np.allclose(r, t.reflectance, rtol=1e-12, atol=1e-15)
    # eval reads the table: the patch straight back along the normal at 0 degrees.
    f = soybean_bsdf.eval(direction(0.0), direction(1.0), [550.0])
    assert f.shape == (1, 1)
    assert f[0, 0] == pytest.approx(t.brdf[0, 0, 0, 0, 1])
    p = soybean_bsdf.pdf(direction(0.0), direction(1.0))
    assert p.shape == (1,) and p[0] == pytest.approx(t.pdf_reflect[0, 0, 0, 0])
    # Between wavelengths: linear.
    f5 = soybean_bsdf.eval(direction(0.0), direction(1.0), [500.0])[0, 0]
    assert f5 == pytest.approx(0.5 * (t.brdf[0, 0, 0, 0, 0] + t.brdf[0, 0, 0, 0, 1]))
    # Reflectance (front) and transmittance tabulated are the exact solver's.
    exact = phyllo.spectrum(
        soybean_bsdf.leaf,
        wavelengths_nm=list(t.wavelengths_nm),
        incidence_deg=30.0,
        source="collimated",
        estimator="exact",
    )["adaxial"]
    assert np.array_equal(t.reflectance[0, 1], exact.reflectance)


def test_from_table_round_trip(soybean_bsdf):
    t = soybean_bsdf.table
    b = phyllo.Bsdf.from_table(soybean_bsdf.leaf, t)
    assert b.table == t
    rng = np.random.default_rng(1)
    wi = rng.normal(size=(100, 3))
    wo = rng.normal(size=(100, 3))
    assert np.array_equal(b.eval(wi, wo, [470.0]), soybean_bsdf.eval(wi, wo, [470.0]))
    assert np.array_equal(b.pdf(wi, wo), soybean_bsdf.pdf(wi, wo))


def test_abmb_hero_wavelength_sampler():
    bsdf = phyllo.Bsdf(phyllo.Leaf.preset("soybean-0219"))
    assert not bsdf.reuses_paths
    assert bsdf.wavelength_range_nm == (400.0, 2500.0)
    s = bsdf.sample(np.tile(direction(10.0), (2000, 1)), [500.0, 900.0, 1500.0, 2000.0])
    # One wavelength per sample carries weight k = 4, the others 0.
    nonzero = (s.weight > 0).sum(axis=1)
    assert set(np.unique(nonzero)) <= {0, 1}
    assert np.all(s.weight[s.weight > 0] == 4.0)


def test_bad_input_is_one_line_value_error(soybean_bsdf):
    wi = np.array([[0.0, 0.0, 1.0]])
    cases = [
        (lambda: soybean_bsdf.sample(wi, [350.0]), "wavelengths_nm"),
        (lambda: soybean_bsdf.sample(np.zeros((2, 2)), [500.0]), "wi"),
        (lambda: soybean_bsdf.sample(wi, np.zeros((3, 2)) + 500), "wavelengths_nm"),
        (lambda: soybean_bsdf.sample(wi, [500.0], seed=-1), "seed"),
        (lambda: soybean_bsdf.sample(wi, [500.0], keys=[1, 2]), "keys"),
        (lambda: soybean_bsdf.eval(wi, np.zeros((2, 3)), [500.0]), "wo"),
        (
            lambda: phyllo.Bsdf(soybean_bsdf.leaf, incidence_deg=[0.0, 95.0]).table,
            "incidence",
        ),
        (lambda: phyllo.Bsdf(soybean_bsdf.leaf, patches="18x35").table, "patches"),
        (lambda: phyllo.Bsdf(soybean_bsdf.leaf, rays=0).table, "rays"),
    ]
    for call, field in cases:
        with pytest.raises(ValueError) as e:
            call()
        msg = str(e.value)
        assert field in msg and "\n" not in msg, msg
    # Grazing light is an absorbed sample, not an error.
    s = soybean_bsdf.sample(np.array([[1.0, 0.0, 0.0]]), [500.0])
    assert s.absorbed[0] and s.weight[0, 0] == 0.0


def test_eval_and_pdf_take_samples_as_they_come_absorbed_ones_at_zero(soybean_bsdf):
    """``eval(wi, s.wo)`` on a batch of samples (the README's snippet): an absorbed
    sample's ``wo`` of zeros gives f = pdf = 0, the others their table values."""
    wi = np.array([[0.0, 0.5, 0.866]] * 2000)
    s = soybean_bsdf.sample(wi, [550.0], seed=1)
    assert s.absorbed.any() and not s.absorbed.all()
    assert np.all(s.wo[s.absorbed] == 0.0)
    f = soybean_bsdf.eval(wi, s.wo, [550.0])
    p = soybean_bsdf.pdf(wi, s.wo)
    assert np.all(f[s.absorbed] == 0.0) and np.all(p[s.absorbed] == 0.0)
    live = ~s.absorbed
    np.testing.assert_array_equal(
        f[live], soybean_bsdf.eval(wi[live], s.wo[live], [550.0])
    )
    np.testing.assert_array_equal(p[live], soybean_bsdf.pdf(wi[live], s.wo[live]))
    assert np.all(p[live] > 0.0)
    # A zero incoming direction stays an error.
    with pytest.raises(ValueError, match="invalid wi: row 0 is"):
        soybean_bsdf.eval(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]), [550.0])
