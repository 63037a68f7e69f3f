"""ABM-B and ABM-U from Python: presets, keyword arguments, the reference program's
JSON sample files, the 400-2500 nm grid, two physical facts, and refusals."""

import math
import pathlib
import pickle

import numpy as np
import pytest

import phyllo

SAMPLES = (
    pathlib.Path(__file__).resolve().parents[2]
    / "crates"
    / "phyllo-core"
    / "data"
    / "npsg"
    / "samples"
)

#: The reference's lopex_0219_0220.json as keyword arguments (ABM-B).
SOYBEAN = {
    "thickness_m": 1.66e-4,
    "mesophyll_fraction": 0.5,
    "chlorophyll_a_g_cm3": 0.0039775,
    "chlorophyll_b_g_cm3": 0.0011613,
    "carotenoids_g_cm3": 0.0011323,
    "protein_g_cm3": 0.0787059,
    "cellulose_g_cm3": 0.0377565,
    "lignin_g_cm3": 0.0107441,
    "cuticle_undulations": 5.0,
    "epidermis_cell_caps": 5.0,
    "palisade_cell_caps": 1.0,
    "spongy_cell_caps": 5.0,
}

#: lopex_0141_0142.json as keyword arguments (ABM-U: no palisade).
CORN = {
    "thickness_m": 2.04e-4,
    "mesophyll_fraction": 0.8,
    "chlorophyll_a_g_cm3": 0.002895146,
    "chlorophyll_b_g_cm3": 0.00079866,
    "carotenoids_g_cm3": 0.000658895,
    "protein_g_cm3": 0.05308714,
    "cellulose_g_cm3": 0.0,
    "lignin_g_cm3": 0.059245619,
    "cuticle_undulations": 10.0,
    "epidermis_cell_caps": 5.0,
    "spongy_cell_caps": 5.0,
}


def test_models_and_presets_are_listed():
    assert {"abmb", "abmu"} <= set(phyllo.MODELS)
    by_name = {p["name"]: p for p in phyllo.presets()}
    assert by_name["soybean-0219"]["model"] == "abmb"
    assert by_name["corn-0141"]["model"] == "abmu"
    assert "lopex_0141_0142.json" in by_name["corn-0141"]["source"]


def test_keyword_arguments_build_the_presets():
    soy = phyllo.Leaf(model="abmb", **SOYBEAN)
    assert soy == phyllo.Leaf.preset("soybean-0219")
    assert soy.model == "abmb"
    assert soy.to_dict()["sieve"] is True
    corn = phyllo.Leaf(model="abmu", **CORN)
    assert corn == phyllo.Leaf.preset("corn-0141")
    assert "palisade_cell_caps" not in corn.to_dict()
    for leaf in (soy, corn):
        assert phyllo.Leaf(**leaf.to_dict()) == leaf
        assert pickle.loads(pickle.dumps(leaf)) == leaf
    assert soy.replace(sieve=False).to_dict()["sieve"] is False


def test_sample_files_read_with_their_model():
    corn = phyllo.Leaf.from_file(SAMPLES / "lopex_0141_0142.json", model="abmu")
    assert corn == phyllo.Leaf.preset("corn-0141")
    soy = phyllo.Leaf.from_file(str(SAMPLES / "lopex_0219_0220.json"), model="abmb")
    assert soy == phyllo.Leaf.preset("soybean-0219")


def test_a_sample_file_needs_a_model_and_a_toml_file_refuses_one(tmp_path):
    with pytest.raises(ValueError, match="model"):
        phyllo.Leaf.from_file(SAMPLES / "lopex_0219_0220.json")
    with pytest.raises(ValueError, match="model"):
        phyllo.Leaf.from_file(SAMPLES / "lopex_0219_0220.json", model="abm97")
    toml = tmp_path / "soy.toml"
    toml.write_text(
        'model = "abmb"\n' + "".join(f"{k} = {v!r}\n" for k, v in SOYBEAN.items())
    )
    assert phyllo.Leaf.from_file(toml) == phyllo.Leaf.preset("soybean-0219")
    with pytest.raises(ValueError, match="model"):
        phyllo.Leaf.from_file(toml, model="abmb")


def test_default_grid_is_400_to_2500_nm_every_5_nm():
    leaf = phyllo.Leaf.preset("soybean-0219")
    w = leaf.default_wavelengths_nm()
    assert len(w) == 421 and w[0] == 400.0 and w[-1] == 2500.0
    assert np.all(np.diff(w) == 5.0)
    assert leaf.wavelength_range_nm == (400.0, 2500.0)
    spec = phyllo.spectrum(leaf, rays=100, seed=1)
    face = spec["adaxial"]
    assert len(face) == 421
    np.testing.assert_allclose(
        face.reflectance + face.transmittance + face.absorptance, 1.0, atol=1e-12
    )


def _z(a, se_a, b, se_b):
    return (a - b) / math.sqrt(se_a**2 + se_b**2)


def test_corn_reflects_alike_from_both_sides():
    # corn-0141's stack is its own mirror image (d_sp = d_ep), so both sides have the
    # same reflectance and transmittance in expectation.
    leaf = phyllo.Leaf.preset("corn-0141")
    spec = phyllo.spectrum(
        leaf, side="both", wavelengths_nm=[900.0], rays=40_000, seed=3
    )
    a, b = spec["adaxial"], spec["abaxial"]
    assert (
        abs(
            _z(
                a.reflectance[0],
                a.reflectance_se[0],
                b.reflectance[0],
                b.reflectance_se[0],
            )
        )
        < 4
    )
    assert (
        abs(
            _z(
                a.transmittance[0],
                a.transmittance_se[0],
                b.transmittance[0],
                b.transmittance_se[0],
            )
        )
        < 4
    )


def test_sieve_effect_absorbs_less_in_the_near_infrared():
    on = phyllo.Leaf.preset("soybean-0219")
    off = on.replace(sieve=False)
    kw = {"wavelengths_nm": [1000.0], "rays": 40_000, "source": "collimated"}
    a = phyllo.spectrum(on, seed=1, **kw)["adaxial"]
    b = phyllo.spectrum(off, seed=2, **kw)["adaxial"]
    assert (
        _z(b.absorptance[0], b.absorptance_se[0], a.absorptance[0], a.absorptance_se[0])
        > 4
    )


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"mesophyll_fraction": 0.0}, "mesophyll_fraction"),
        ({"mesophyll_fraction": 1.5}, "mesophyll_fraction"),
        ({"thickness_m": float("nan")}, "thickness_m"),
        ({"thickness_m": 0.0}, "thickness_m"),
        ({"protein_g_cm3": -0.01}, "protein_g_cm3"),
        ({"lignin_g_cm3": float("inf")}, "lignin_g_cm3"),
        ({"spongy_cell_caps": -1.0}, "spongy_cell_caps"),
        ({"palisade_cell_caps": None}, "palisade_cell_caps"),
        ({"water_g_cm3": 0.5}, "water_g_cm3"),
        ({"sieve": "yes"}, "sieve"),
    ],
)
def test_bad_abmb_parameters_raise_value_error(changes, field):
    params = {**SOYBEAN, **changes}
    params = {k: v for k, v in params.items() if v is not None}
    with pytest.raises(ValueError, match=field):
        phyllo.Leaf(model="abmb", **params)


def test_a_palisade_on_abmu_is_refused_with_the_reason():
    with pytest.raises(ValueError, match="no palisade"):
        phyllo.Leaf(model="abmu", **CORN, palisade_cell_caps=1.0)


def test_wavelengths_outside_400_to_2500_nm_are_refused():
    leaf = phyllo.Leaf.preset("corn-0141")
    for w in (399.0, 2501.0, float("nan")):
        with pytest.raises(ValueError, match="wavelength"):
            phyllo.spectrum(leaf, wavelengths_nm=[w], rays=10)
