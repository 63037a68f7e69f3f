"""``phyllo serve``, against a server in a child process on 127.0.0.1 (a free
port, stopped by its PID): the parameter tables, presets and measured spectra the page starts from."""

from __future__ import annotations

import json

import phyllo
from phyllo import _phyllo
from phyllo.serve import _gonio
from phyllo.serve._leaf import CHOICES, FLAGS
from serve_common import core_message, error_of, request

# --- the parameter tables, presets, measured spectra ------------------------------


def test_info_gives_the_page_everything_it_starts_from(server):
    status, headers, data = request(server, "GET", "/api/info")
    info = json.loads(data)
    assert status == 200 and headers["content-type"] == "application/json"
    assert info["version"] == phyllo.__version__
    assert [m["name"] for m in info["models"]] == _phyllo.MODELS
    assert [p["name"] for p in info["presets"]] == [p["name"] for p in phyllo.presets()]
    assert {m["id"] for m in info["measured"]} >= {"soybean", "0141-0142"}
    assert info["limits"]["gonio"]["max_rays"] == _gonio.MAX_RAYS


def test_models_carry_the_cores_parameter_tables_as_they_are(server):
    models = json.loads(request(server, "GET", "/api/models")[2])
    for m in models:
        assert m["parameters"] == _phyllo.parameters(m["name"])
        leaf = phyllo.Leaf.preset(
            next(p["name"] for p in phyllo.presets() if p["model"] == m["name"])
        )
        assert m["wavelength_range_nm"] == list(leaf.wavelength_range_nm)
    abm97 = next(m for m in models if m["name"] == "abm97")
    assert abm97["default_wavelengths"] == "400:700:5"


def test_parameters_of_a_model_and_of_no_model(server):
    status, _, data = request(server, "GET", "/api/parameters/abmb")
    assert status == 200 and json.loads(data) == _phyllo.parameters("abmb")
    assert error_of(server, "GET", "/api/parameters/abm98") == (
        400,
        core_message(lambda: _phyllo.parameters("abm98")),
    )


def test_presets_carry_their_leaves(server):
    presets = json.loads(request(server, "GET", "/api/presets")[2])
    for p in presets:
        assert p["leaf"] == phyllo.Leaf.preset(p["name"]).to_dict()


def test_measured_spectra_list_and_data(server):
    listed = json.loads(request(server, "GET", "/api/measured")[2])
    assert all(set(m) == {"id", "name", "provenance"} for m in listed)
    status, _, data = request(server, "GET", "/api/measured/soybean")
    soy = json.loads(data)
    assert status == 200 and soy["name"] == "LOPEX93 soybean 0116"
    assert len(soy["wavelength_nm"]) == 2101 and soy["wavelength_nm"][0] == 400.0
    i = soy["wavelength_nm"].index(550.0)
    assert (soy["reflectance"][i], soy["transmittance"][i]) == (0.128, 0.159)
    status, message = error_of(server, "GET", "/api/measured/oak")
    assert status == 400 and message.startswith(
        'unknown measured spectrum: "oak" (allowed: 0141-0142'
    )


def test_the_choices_and_flags_the_page_offers_are_the_cores():
    for model, choices in CHOICES.items():
        preset = next(p["name"] for p in phyllo.presets() if p["model"] == model)
        leaf = phyllo.Leaf.preset(preset)
        for key, values in choices.items():
            for v in values:
                assert leaf.replace(**{key: v}).to_dict()[key] == v
            message = core_message(
                lambda k=key, leaf=leaf: leaf.replace(**{k: "none-such"})
            )
            assert all(f"`{v}`" in message for v in values), message
        for key in FLAGS[model]:
            assert leaf.replace(**{key: False}).to_dict()[key] is False


def test_the_incidence_range_the_page_offers_is_the_cores(server, soybean):
    """The range ``GET /api/info`` gives the page is the one the core takes: its
    ends, inclusive or not as declared, and just past them."""
    status, _, data = request(server, "GET", "/api/info")
    assert status == 200
    inc = json.loads(data)["instrument"]["incidence_deg"]
    lo, hi = inc["min"], inc["max"]
    assert inc["min"] <= inc["default"] < inc["max"]

    def takes(deg):
        try:
            phyllo.spectrum(
                soybean, incidence_deg=deg, wavelengths_nm=[550], estimator="exact"
            )
        except ValueError:
            return False
        return True

    assert takes(lo) == inc["min_inclusive"] and takes(hi) == inc["max_inclusive"]
    assert takes(lo + 1e-9) and takes(hi - 1e-9) and takes(inc["default"])
    assert not takes(lo - 1e-9) and not takes(hi + 1e-9)
