"""Leaves: presets, files, keyword arguments, and the refusals of bad parameters."""

import copy
import math
import pickle
import re

import pytest

import phyllo
from conftest import SOYBEAN_KWARGS, SOYBEAN_TOML


def test_preset_file_text_and_kwargs_build_the_same_leaf(soybean, tmp_path):
    path = tmp_path / "soy.toml"
    path.write_text(SOYBEAN_TOML)
    assert phyllo.Leaf.from_file(path) == soybean
    assert phyllo.Leaf.from_file(str(path)) == soybean
    assert phyllo.Leaf.from_toml(SOYBEAN_TOML) == soybean
    assert phyllo.Leaf(**SOYBEAN_KWARGS) == soybean
    assert phyllo.Leaf(**soybean.to_dict()) == soybean


def test_leaf_reports_its_model_and_parameters(soybean):
    assert soybean.model == "abm97"
    d = soybean.to_dict()
    assert d["model"] == "abm97"
    assert d["eta_c"] == 1.6 and d["chlorophyll_ug_cm2"] == 43.62
    assert d["chlorophyll_sac"] == "npsg" and d["carotenoids_ug_cm2"] == 0.0
    assert list(d)[:2] == ["model", "eta_c"]  # the file's order, not sorted


def test_repr_rebuilds_the_leaf(soybean):
    r = repr(soybean)
    assert r.startswith("Leaf(model='abm97', eta_c=1.6")
    assert eval(r, {"Leaf": phyllo.Leaf}) == soybean


def test_leaf_pickles_and_copies(soybean):
    reduced = phyllo.Leaf.preset("soybean-1997-reduced")
    for leaf in (soybean, reduced):
        assert pickle.loads(pickle.dumps(leaf)) == leaf
        assert copy.deepcopy(leaf) == leaf


def test_replace_changes_one_parameter(soybean):
    pale = soybean.replace(chlorophyll_ug_cm2=20.0)
    assert pale.to_dict()["chlorophyll_ug_cm2"] == 20.0
    assert pale != soybean
    assert pale.replace(chlorophyll_ug_cm2=43.62) == soybean
    reduced = soybean.replace(model="abm97-reduced", eta_a=None)
    assert reduced == phyllo.Leaf.preset("soybean-1997-reduced")


def test_presets_list_names_models_and_sources():
    ps = phyllo.presets()
    names = [p["name"] for p in ps]
    assert "soybean-1997" in names
    for p in ps:
        assert set(p) == {"name", "model", "source"}
        assert p["model"] in phyllo.MODELS
        assert phyllo.Leaf.preset(p["name"]).model == p["model"]


def test_default_grid_is_the_papers_400_to_700_nm(soybean):
    w = soybean.default_wavelengths_nm()
    assert w[0] == 400.0 and w[-1] == 700.0 and len(w) == 61
    lo, hi = soybean.wavelength_range_nm
    assert lo <= 400.0 and hi >= 700.0


@pytest.mark.parametrize(
    "build, words",
    [
        (lambda: phyllo.Leaf.preset("oak"), ["preset", "oak", "soybean-1997"]),
        (
            lambda: phyllo.Leaf(**SOYBEAN_KWARGS, colour=3),
            ["unknown key colour", "allowed", "eta_c"],
        ),
        (
            lambda: phyllo.Leaf(**{**SOYBEAN_KWARGS, "eta_m": 0.9}),
            ["eta_m", "0.9", ">= 1"],
        ),
        (lambda: phyllo.Leaf(**{**SOYBEAN_KWARGS, "ob": math.nan}), ["ob", "NaN"]),
        (lambda: phyllo.Leaf(**{**SOYBEAN_KWARGS, "eta_c": "high"}), ["eta_c"]),
        (lambda: phyllo.Leaf(**{**SOYBEAN_KWARGS, "eta_c": True}), ["eta_c"]),
        (lambda: phyllo.Leaf(**{**SOYBEAN_KWARGS, "eta_a": None}), ["eta_a"]),
        (
            lambda: phyllo.Leaf(**{**SOYBEAN_KWARGS, "model": "prospect"}),
            ["model", "prospect"],
        ),
        (
            lambda: phyllo.Leaf(**{**SOYBEAN_KWARGS, "mesophyll_thickness_cm": 0}),
            ["mesophyll_thickness_cm", ">= 0.0001"],
        ),
        (
            lambda: phyllo.Leaf.from_toml("model = 'abm97'\neta_c = = 1\n", "x.toml"),
            ["x.toml", "line 2"],
        ),
    ],
)
def test_bad_leaf_is_a_one_line_value_error_naming_the_field(build, words):
    with pytest.raises(ValueError) as info:
        build()
    msg = str(info.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_missing_leaf_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        phyllo.Leaf.from_file(tmp_path / "none.toml")


def test_error_text_is_the_cores(soybean):
    # The same one line the CLI prints (the core's `Error` Display).
    with pytest.raises(
        ValueError,
        match=re.escape("invalid eta_m: 0.9 (allowed: a finite number >= 1 and <= 3)"),
    ):
        soybean.replace(eta_m=0.9)
