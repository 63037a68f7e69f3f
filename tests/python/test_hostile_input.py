"""Hostile input to the Python API: integers beyond 64 bits, numpy booleans, strings
for booleans, NaN and zero directions, wavelengths outside the data, files that are
not UTF-8, models a function cannot take. Each is refused with one line naming the
field (``ValueError``), or accepted where it is a fine value."""

from __future__ import annotations

import numpy as np
import pytest

import phyllo

HUGE = 2**64  # one more than the largest 64-bit unsigned integer


@pytest.fixture(scope="module")
def leaf():
    return phyllo.Leaf.preset("soybean-1997")


@pytest.fixture(scope="module")
def bsdf(leaf):
    return phyllo.Bsdf(
        leaf, wavelengths_nm=[450.0, 550.0], incidence_deg=[0.0, 45.0, 89.0],
        patches="6x8", rays=2_000,
    )  # fmt: skip


def _one_line_naming(call, field: str) -> str:
    with pytest.raises(ValueError) as e:
        call()
    msg = str(e.value)
    assert "\n" not in msg and field in msg, msg
    return msg


@pytest.mark.parametrize("value", [HUGE, 2**70, 10**30])
@pytest.mark.parametrize(
    "field, call",
    [
        ("seed", lambda leaf, v: phyllo.spectrum(leaf, rays=100, seed=v)),
        ("rays", lambda leaf, v: phyllo.spectrum(leaf, rays=v)),
        ("threads", lambda leaf, v: phyllo.spectrum(leaf, rays=100, threads=v)),
        ("seed", lambda leaf, v: phyllo.goniophotometer(leaf, rays=100, seed=v)),
        ("rays", lambda leaf, v: phyllo.goniophotometer(leaf, rays=v)),
        ("patches", lambda leaf, v: phyllo.goniophotometer(leaf, patches=(v, 40))),
        ("seed", lambda leaf, v: phyllo.interactions(leaf, rays=100, seed=v)),
        ("rays", lambda leaf, v: phyllo.interactions(leaf, rays=v)),
        ("seed", lambda leaf, v: phyllo.walk(leaf, rays=100, seed=v)),
        ("rays", lambda leaf, v: phyllo.walk(leaf, rays=v)),
        ("seed", lambda leaf, v: phyllo.Bsdf(leaf, seed=v, rays=100).table),
        ("rays", lambda leaf, v: phyllo.Bsdf(leaf, rays=v).table),
        ("ob", lambda leaf, v: leaf.replace(ob=v)),
    ],
)
def test_an_integer_beyond_64_bits_is_a_value_error_naming_the_field(
    leaf, field, call, value
):
    _one_line_naming(lambda: call(leaf, value), field)


def test_max_events_beyond_64_bits_is_a_value_error(leaf):
    _one_line_naming(lambda: phyllo.interactions(leaf, max_events=HUGE), "max_events")


@pytest.mark.parametrize("field", ["seed", "threads"])
def test_sample_integers_beyond_64_bits_are_value_errors(bsdf, field):
    wi = np.array([[0.0, 0.0, 1.0]])
    _one_line_naming(lambda: bsdf.sample(wi, [550.0], **{field: HUGE}), field)


@pytest.mark.parametrize("keys", [[HUGE], [-1], [True], [0.5], ["a"]])
def test_sample_keys_beyond_64_bits_or_not_integers_are_value_errors(bsdf, keys):
    wi = np.array([[0.0, 0.0, 1.0]])
    msg = _one_line_naming(lambda: bsdf.sample(wi, [550.0], keys=keys), "keys")
    assert "2^64" in msg


def test_numpy_booleans_are_booleans(leaf, bsdf):
    abmb = phyllo.Leaf.preset("soybean-0219")
    assert abmb.replace(sieve=np.bool_(False)).to_dict()["sieve"] is False
    params = {**abmb.to_dict(), "sieve": np.bool_(False)}
    assert phyllo.Leaf(**params) == abmb.replace(sieve=False)
    a = phyllo.spectrum(leaf, wavelengths_nm=[550.0], rays=1000, roulette=np.bool_(1))
    b = phyllo.spectrum(leaf, wavelengths_nm=[550.0], rays=1000, roulette=True)
    assert np.array_equal(a["adaxial"].reflectance, b["adaxial"].reflectance)
    wi = np.array([[0.0, 0.0, 1.0]] * 10)
    s1 = bsdf.sample(wi, [550.0], roulette=np.bool_(False), seed=3)
    s2 = bsdf.sample(wi, [550.0], roulette=False, seed=3)
    assert np.array_equal(s1.weight, s2.weight)


@pytest.mark.parametrize("value", ["x", "True", 1, 0.0, None])
def test_sample_roulette_must_be_a_boolean(bsdf, value):
    wi = np.array([[0.0, 0.0, 1.0]])
    if value is None:  # the default
        bsdf.sample(wi, [550.0], roulette=value)
        return
    msg = _one_line_naming(lambda: bsdf.sample(wi, [550.0], roulette=value), "roulette")
    assert "True or False" in msg


@pytest.mark.parametrize(
    "row", [[np.nan, 0.0, 1.0], [0.0, np.inf, 1.0], [0.0, 0.0, -np.inf], [0, 0, 0]]
)
def test_a_direction_that_is_not_finite_or_has_no_length_is_refused(bsdf, row):
    good = [0.0, 0.6, 0.8]
    wi = np.array([good, good, row])
    msg = _one_line_naming(lambda: bsdf.sample(wi, [550.0]), "wi")
    assert "row 2" in msg
    msg = _one_line_naming(lambda: bsdf.eval(wi, np.array([good] * 3), [550.0]), "wi")
    assert "row 2" in msg
    if row == [0, 0, 0]:
        # A wo of zeros is an absorbed sample's (Bsdf.sample gives it): density 0.
        p = bsdf.pdf(np.array([good] * 3), wi)
        assert p[2] == 0.0 and np.all(p[:2] > 0.0)
        return
    msg = _one_line_naming(lambda: bsdf.pdf(np.array([good] * 3), wi), "wo")
    assert "row 2" in msg


@pytest.mark.parametrize("wavelength_nm", [399.0, 2600.0, 350.0])
def test_eval_refuses_the_wavelengths_sample_refuses(bsdf, wavelength_nm):
    wi = np.array([[0.0, 0.0, 1.0]])
    by_sample = _one_line_naming(
        lambda: bsdf.sample(wi, [wavelength_nm]), "wavelengths_nm"
    )
    by_eval = _one_line_naming(
        lambda: bsdf.eval(wi, wi, [550.0, wavelength_nm]), "wavelengths_nm"
    )
    assert by_eval == by_sample
    per_query = np.array([[550.0, wavelength_nm]])
    assert (
        _one_line_naming(lambda: bsdf.eval(wi, wi, per_query), "wavelengths_nm")
        == by_sample
    )


def test_from_table_refuses_a_table_of_another_leaf(leaf, bsdf):
    other = leaf.replace(eta_c=1.5)
    msg = _one_line_naming(lambda: phyllo.Bsdf.from_table(other, bsdf.table), "table")
    assert "another leaf" in msg and "eta_c" in msg
    assert phyllo.Bsdf.from_table(leaf, bsdf.table).table == bsdf.table


def test_a_leaf_file_that_is_not_utf8_is_named(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'model = "abm97"\n# r\xe9sum\xe9\n')
    msg = _one_line_naming(lambda: phyllo.Leaf.from_file(path), str(path))
    assert "UTF-8" in msg


def test_walk_on_abmb_says_path_sets_need_constant_indices():
    abmb = phyllo.Leaf.preset("soybean-0219")
    msg = _one_line_naming(lambda: phyllo.walk(abmb, rays=100), "abmb")
    assert "path set" in msg and "vary with wavelength" in msg
    assert "estimator" not in msg


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: phyllo.sail(phyllo.Leaf.preset("soybean-0219"), lai=True), "lai"),
        (lambda: phyllo.sail(phyllo.Leaf.preset("soybean-0219"), lai=10**400), "lai"),
        (lambda: phyllo.invert("lopex:soybean", model="abmb", seed=1.5), "seed"),
        (lambda: phyllo.invert("lopex:soybean", model="abmb", prior=5), "prior"),
        (lambda: phyllo.invert("lopex:soybean", model="abmb", free=5), "free"),
        (
            lambda: phyllo.invert("lopex:soybean", model="abmb", noise_sd="0.01"),
            "noise_sd",
        ),
    ],
)
def test_a_python_argument_of_the_wrong_kind_is_one_line_naming_it(call, field):
    """Flags, text, huge integers and other kinds where a number, an integer or a
    mapping belongs: InvalidParameter naming the argument, not a TypeError or a
    silently converted value."""
    pytest.importorskip("scipy")
    pytest.importorskip("prosail")
    with pytest.raises(phyllo.InvalidParameter) as e:
        call()
    assert e.value.field.startswith(field) and "\n" not in str(e.value)
    assert len(str(e.value)) < 400


def test_lut_workers_must_be_a_positive_integer(tmp_path):
    pytest.importorskip("distributed")
    for bad in (0, "2", 1.5, True):
        with pytest.raises(phyllo.InvalidParameter, match="invalid workers: "):
            phyllo.lut(
                model="abm97",
                vary={"chlorophyll_ug_cm2": (5.0, 80.0)},
                samples=2,
                wavelengths_nm=[500.0],
                workers=bad,
                store=str(tmp_path / "t.zarr"),
            )
    assert list(tmp_path.iterdir()) == []


def test_an_underdetermined_fit_is_refused_not_reported_with_tiny_uncertainties():
    """One wavelength (R and T: 2 values) for 4 free parameters: refused, naming the
    counts; with the noise known, as many values as parameters will do."""
    pytest.importorskip("scipy")
    with pytest.raises(phyllo.InvalidParameter) as e:
        phyllo.invert("lopex:soybean", model="abmb", wavelengths_nm=[550.0])
    assert e.value.field == "wavelengths_nm"
    assert "give 2 measured value(s) for 4 free parameters" in str(e.value)
    fit = phyllo.invert(
        "lopex:soybean", model="abmb", wavelengths_nm=[550.0, 700.0], noise_sd=0.01
    )
    assert all(v > 0 for v in fit.uncertainty.values())


def test_weights_are_relative_a_tiny_uniform_weight_fits_as_one_does():
    """A uniform weight of 1e-30 is the same fit as 1 (it returned the start leaf
    unfitted, with uncertainties as if fitted)."""
    pytest.importorskip("scipy")
    m = phyllo.measured.lopex("soybean")
    w = np.arange(400.0, 2501.0, 50.0)
    one = phyllo.invert(m, model="abmb", wavelengths_nm=w)
    tiny = phyllo.invert(
        m, model="abmb", wavelengths_nm=w, weights=np.full(len(m.wavelength_nm), 1e-30)
    )
    assert tiny.values == pytest.approx(one.values, rel=1e-9)
    assert tiny.uncertainty == pytest.approx(one.uncertainty, rel=1e-6)
