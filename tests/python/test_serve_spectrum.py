"""``phyllo serve``, against a server in a child process on 127.0.0.1 (a free
port, stopped by its PID): the spectrum (byte for byte the command line's) and leaf files."""

from __future__ import annotations

import json
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

import phyllo
from phyllo import _phyllo
from serve_common import (
    ROOT,
    SAMPLE_JSON,
    SOY,
    SOY_DICT,
    _phyllo_cli,
    core_message,
    error_of,
    request,
)

# --- the spectrum ----------------------------------------------------------------


def _cli_text(args):
    out = subprocess.run(
        [_phyllo_cli(), "spectrum", *args, "--estimator", "exact"],
        capture_output=True,
        text=True,
        check=True,
    )
    return out.stdout


@pytest.mark.parametrize(
    "body, args",
    [
        (
            {"preset": "soybean-1997", "side": "both"},
            ["--preset", "soybean-1997", "--side", "both"],
        ),
        (
            {
                "preset": "soybean-0219",
                "wavelengths": "400:2500:50",
                "incidence": 20,
                "source": "collimated",
                "side": "abaxial",
            },
            [
                "--preset",
                "soybean-0219",
                "--wavelengths",
                "400:2500:50",
                "--incidence",
                "20",
                "--source",
                "collimated",
                "--side",
                "abaxial",
            ],
        ),
        (
            {
                "preset": "corn-0141",
                "wavelengths": [450, 550.5, 680],
                "grid": 16,
                "format": "csv",
            },
            [
                "--preset",
                "corn-0141",
                "--wavelengths",
                "450,550.5,680",
                "--grid",
                "16",
                "--format",
                "csv",
            ],
        ),
    ],
)
def test_the_spectrum_is_what_the_command_line_prints(server, body, args):
    status, headers, data = request(server, "POST", "/api/spectrum", body)
    assert status == 200, data
    fmt = body.get("format", "json")
    if "--format" not in args:
        args = [*args, "--format", "json"]
    assert data.decode() == _cli_text(args)
    assert headers["content-type"].startswith(
        "application/json" if fmt == "json" else "text/csv"
    )
    assert headers["server-timing"].startswith("solve;dur=")


@pytest.mark.parametrize(
    "preset, changes",
    [
        (
            "soybean-0219",
            [
                {"chlorophyll_a_g_cm3": 0.003},
                {"thickness_m": 2e-4},
                {"cuticle_undulations": 7.0},
                {"carotenoids_g_cm3": 0.002},
            ],
        ),
        (
            "soybean-1997",
            [
                {"chlorophyll_ug_cm2": 20.0},
                {"ob": 6.0},
                {"mesophyll_thickness_cm": 0.01},
            ],
        ),
    ],
)
def test_a_kept_geometry_gives_the_command_lines_spectrum(
    server, tmp_path, preset, changes
):
    # Slider moves one after another, as the page sends them: an absorber or a
    # thickness reuses the solver worker's prepared geometry, an index or a lobe
    # prepares another; every answer is the command line's text for its leaf.
    leaf = phyllo.Leaf.preset(preset).to_dict()
    for i, change in enumerate(changes):
        leaf.update(change)
        status, _, data = request(
            server, "POST", "/api/spectrum", {"leaf": leaf, "side": "both"}
        )
        assert status == 200, data
        f = tmp_path / f"leaf{i}.toml"
        f.write_bytes(request(server, "POST", "/api/leaf/toml", {"leaf": leaf})[2])
        assert data.decode() == _cli_text(
            ["--leaf", str(f), "--side", "both", "--format", "json"]
        ), change


def test_a_pigment_change_is_solved_on_the_kept_geometry(monkeypatch):
    from phyllo._geometry_cache import GeometryCache
    from phyllo.serve import _spectrum

    cache = GeometryCache(2)
    monkeypatch.setattr(_spectrum, "GEOMETRIES", cache)
    leaf = phyllo.Leaf.preset("soybean-0219").to_dict()
    first, _ = _spectrum.spectrum_text({"leaf": leaf, "wavelengths": "500:900:100"})
    [kept] = cache.kept()
    leaf["chlorophyll_a_g_cm3"] = 0.002
    second, _ = _spectrum.spectrum_text({"leaf": leaf, "wavelengths": "500:900:100"})
    assert len(cache) == 1 and cache.kept()[0] is kept
    fresh = phyllo.spectrum(
        phyllo.Leaf.preset("soybean-0219").replace(chlorophyll_a_g_cm3=0.002),
        estimator="exact",
        wavelengths_nm="500:900:100",
    )
    assert second == _phyllo.format_result("spectrum", fresh.to_json(), "json")
    assert second != first
    leaf["cuticle_undulations"] = 9.0
    _spectrum.spectrum_text({"leaf": leaf, "wavelengths": "500:900:100"})
    assert len(cache) == 2 and cache.kept()[0] is kept


def test_a_leaf_object_is_a_leaf_file(server, tmp_path):
    leaf = phyllo.Leaf.preset("soybean-1997").replace(chlorophyll_ug_cm2=20.5).to_dict()
    status, _, data = request(
        server, "POST", "/api/spectrum", {"leaf": leaf, "side": "both"}
    )
    assert status == 200
    status, headers, toml = request(server, "POST", "/api/leaf/toml", {"leaf": leaf})
    assert (
        status == 200
        and headers["content-disposition"] == 'attachment; filename="leaf.toml"'
    )
    f = tmp_path / "leaf.toml"
    f.write_bytes(toml)
    assert phyllo.Leaf.from_file(f).to_dict() == leaf
    assert data.decode() == _cli_text(
        ["--leaf", str(f), "--side", "both", "--format", "json"]
    )


def test_every_presets_leaf_file_reads_back_to_the_preset(server):
    for p in phyllo.presets():
        status, _, toml = request(
            server, "POST", "/api/leaf/toml", {"preset": p["name"]}
        )
        assert status == 200
        assert phyllo.Leaf.from_toml(toml.decode()) == phyllo.Leaf.preset(p["name"])


@pytest.mark.parametrize(
    "body, expected",
    [
        (
            {"preset": "soybean-1997", "side": "up"},
            lambda: phyllo.spectrum(SOY, side="up", estimator="exact"),
        ),
        (
            {"preset": "soybean-1997", "wavelengths": "300:700:5"},
            lambda: phyllo.spectrum(SOY, wavelengths_nm="300:700:5", estimator="exact"),
        ),
        (
            {"preset": "soybean-1997", "wavelengths": "abc"},
            lambda: phyllo.spectrum(SOY, wavelengths_nm="abc", estimator="exact"),
        ),
        (
            {"preset": "soybean-1997", "wavelengths": []},
            lambda: phyllo.spectrum(SOY, wavelengths_nm=[], estimator="exact"),
        ),
        (
            {"preset": "soybean-1997", "incidence": 90},
            lambda: phyllo.spectrum(SOY, incidence_deg=90, estimator="exact"),
        ),
        (
            {"preset": "soybean-1997", "incidence": "x"},
            lambda: phyllo.spectrum(SOY, incidence_deg="x", estimator="exact"),
        ),
        (
            {"preset": "soybean-1997", "source": "laser"},
            lambda: phyllo.spectrum(SOY, source="laser", estimator="exact"),
        ),
        (
            {"preset": "soybean-1997", "grid": 7},
            lambda: phyllo.spectrum(SOY, grid=7, estimator="exact"),
        ),
        ({"preset": "oak"}, lambda: phyllo.Leaf.preset("oak")),
        (
            {"leaf": {**SOY_DICT, "chlorophyll_ug_cm2": 400}},
            lambda: SOY.replace(chlorophyll_ug_cm2=400),
        ),
        (
            {"leaf": {**SOY_DICT, "chlorophyll_ug_cm2": "a"}},
            lambda: SOY.replace(chlorophyll_ug_cm2="a"),
        ),
        (
            {"leaf": {**SOY_DICT, "colour": "green"}},
            lambda: phyllo.Leaf(**{**SOY_DICT, "colour": "green"}),
        ),
        (
            {"leaf": {**SOY_DICT, "model": "abm98"}},
            lambda: phyllo.Leaf(**{**SOY_DICT, "model": "abm98"}),
        ),
        (
            {"leaf": {"model": "abm97", "eta_c": 1.6}},
            lambda: phyllo.Leaf(model="abm97", eta_c=1.6),
        ),
    ],
)
def test_bad_input_is_400_with_the_cores_message(server, body, expected):
    assert error_of(server, "POST", "/api/spectrum", body) == (
        400,
        core_message(expected),
    )


@pytest.mark.parametrize(
    "body, message",
    [
        (
            {"preset": "soybean-1997", "estimator": "analog"},
            (
                'invalid estimator: "analog" (allowed: exact; Monte Carlo runs are the '
                "goniophotometer's, POST /api/gonio)"
            ),
        ),
        (
            {"preset": "soybean-1997", "wavelengths": "400:2500:0.5"},
            (
                'invalid wavelengths: "400:2500:0.5" (allowed: at most 2101 wavelengths a request '
                "in phyllo serve; 4201 asked)"
            ),
        ),
        (
            {"preset": "soybean-1997", "rays": 10},
            (
                'invalid request key: "rays" (allowed: leaf, preset, side, wavelengths, source, '
                "incidence, estimator, grid, format)"
            ),
        ),
        (
            {"preset": "soybean-1997", "format": "xml"},
            'invalid format: "xml" (allowed: json or csv)',
        ),
        (
            {"preset": "soybean-1997", "leaf": SOY_DICT},
            (
                'invalid request: give the leaf as exactly one of "preset" (a name) and "leaf" (an '
                'object of leaf-file keys with "model")'
            ),
        ),
        (
            {},
            (
                'invalid request: give the leaf as exactly one of "preset" (a name) and "leaf" '
                '(an object of leaf-file keys with "model")'
            ),
        ),
        (
            {"leaf": {"eta_c": 1.6}},
            "leaf: missing key `model` (one of abm97, abm97-reduced, abmb, abmu, dorsiventral)",
        ),
        (
            {"leaf": {"model": 5}},
            "unknown model: 5 (allowed: abm97, abm97-reduced, abmb, abmu, dorsiventral)",
        ),
        (
            {"leaf": [1, 2]},
            'invalid leaf: [1, 2] (allowed: an object of leaf-file keys with "model")',
        ),
        ({"preset": 3}, "invalid preset: 3 (allowed: a preset's name)"),
        ([1], "invalid request body: [1] (allowed: a JSON object)"),
    ],
)
def test_the_servers_own_refusals_are_one_line(server, body, message):
    assert error_of(server, "POST", "/api/spectrum", body) == (400, message)


def test_a_body_that_is_not_json_is_400(server):
    status, message = error_of(
        server,
        "POST",
        "/api/spectrum",
        raw=b"{not json",
        headers={"content-type": "application/json"},
    )
    assert status == 400 and message.startswith("invalid request body: not JSON (")


def test_no_input_is_a_500(server):
    """Odd values in every key: each answer is 200 or 400 with one line."""
    odd = [None, True, -1, 0, 1e308, "", "x", [], [None], {}, {"a": 1}, "NaN", 2**70]
    keys = ["side", "wavelengths", "source", "incidence", "grid", "estimator", "format"]
    for i, key in enumerate(keys):
        for v in odd:
            status, _, data = request(
                server, "POST", "/api/spectrum", {"preset": "soybean-1997", key: v}
            )
            assert status in (200, 400), (key, v, status, data)
            if status == 400:
                message = json.loads(data)["error"]
                assert message and "\n" not in message
    for v in odd:
        leaf = {**SOY_DICT, "ob": v}
        status, _, data = request(server, "POST", "/api/spectrum", {"leaf": leaf})
        assert status == (200 if v == 0 else 400), (v, data)


# --- leaf files ------------------------------------------------------------------


def test_an_uploaded_leaf_file_becomes_a_leaf(server):
    text = (ROOT / "tests" / "python" / "conftest.py").read_text()
    toml = text.split('SOYBEAN_TOML = """\\\n', 1)[1].split('"""', 1)[0]
    status, _, data = request(
        server, "POST", "/api/leaf", {"text": toml, "filename": "soy.toml"}
    )
    assert status == 200
    assert json.loads(data) == {"leaf": SOY_DICT, "filename": "soy.toml"}
    sample = SAMPLE_JSON.read_text()
    status, _, data = request(
        server,
        "POST",
        "/api/leaf",
        {"text": sample, "filename": "s.json", "model": "abmu"},
    )
    assert (
        json.loads(data)["leaf"]
        == phyllo.Leaf.from_file(SAMPLE_JSON, model="abmu").to_dict()
    )


def test_an_uploaded_file_never_leaves_the_temporary_directory(server, tmp_path):
    before = set(Path(tempfile.gettempdir()).glob("phyllo-serve-*"))
    name = "../../../" + str(tmp_path / "planted.toml")
    status, message = error_of(
        server,
        "POST",
        "/api/leaf",
        {"text": 'model = "abm97"\neta_c = ', "filename": name},
    )
    assert status == 400
    assert message == core_message(
        lambda: phyllo.Leaf.from_toml('model = "abm97"\neta_c = ', "planted.toml")
    )
    assert not (tmp_path / "planted.toml").exists()
    status, message = error_of(
        server,
        "POST",
        "/api/leaf",
        {"text": SAMPLE_JSON.read_text(), "filename": "a/b\\c.json"},
    )
    named = tmp_path / "c.json"
    shutil.copy(SAMPLE_JSON, named)
    expected = core_message(lambda: phyllo.Leaf.from_file(named))
    assert status == 400 and message == expected.replace(str(named), "c.json")
    assert tempfile.gettempdir() not in message
    assert set(Path(tempfile.gettempdir()).glob("phyllo-serve-*")) == before


@pytest.mark.parametrize(
    "body, message",
    [
        ({"text": 5}, "invalid text: 5 (allowed: the leaf file's text)"),
        ({"text": "", "model": 1}, "invalid model: 1 (allowed: abmb or abmu)"),
        (
            {"text": "", "path": "/etc/passwd"},
            'invalid request key: "path" (allowed: text, filename, model)',
        ),
    ],
)
def test_bad_uploads_are_400(server, body, message):
    assert error_of(server, "POST", "/api/leaf", body) == (400, message)


def test_a_bad_leaf_gets_no_leaf_file(server):
    status, message = error_of(
        server, "POST", "/api/leaf/toml", {"leaf": {**SOY_DICT, "eta_c": 0.5}}
    )
    assert status == 400 and message == core_message(lambda: SOY.replace(eta_c=0.5))
    status, message = error_of(
        server, "POST", "/api/leaf/toml", {"preset": "soybean-1997", "x": 1}
    )
    assert status == 400 and message.startswith('invalid request key: "x"')
