"""``phyllo serve``, against a server in a child process on 127.0.0.1 (a free
port, stopped by its PID): the fits (phyllo.invert's), bounded in size, time and number."""

from __future__ import annotations

import json
import time

import anyio
import pytest

import phyllo
from phyllo import _phyllo
from phyllo.invert import DEFAULT_FREE, parameters
from phyllo.measured import lopex, measured_spectrum, parse_measured
from phyllo.serve import _invert, _solver, create_app
from phyllo.serve._measured import measured as serve_measured
from serve_common import _asgi, _post_and_leave, core_message, error_of, request

# --- fits ------------------------------------------------------------------------

#: A fit of the shipped LOPEX93 soybean on a coarse grid: 106 wavelengths, ABM-B's
#: default four free parameters, well under a second.
SOY_FIT = {
    "measured": "soybean",
    "preset": "soybean-0219",
    "wavelengths": "400:2500:20",
}


def _fit(server, body):
    status, headers, data = request(server, "POST", "/api/invert", body)
    assert status == 200, data
    assert headers["content-type"] == "application/json"
    assert headers["server-timing"].startswith("fit;dur=")
    return json.loads(data)


def test_the_fit_tables_are_phyllo_inverts_own(server):
    info = json.loads(request(server, "GET", "/api/info")[2])["invert"]
    assert info == json.loads(request(server, "GET", "/api/invert")[2])
    assert set(info["models"]) == set(_phyllo.MODELS)
    for model, entry in info["models"].items():
        assert [p["key"] for p in entry["parameters"]] == [
            p.key for p in parameters(model)
        ]
        for got, p in zip(entry["parameters"], parameters(model)):
            assert (got["unit"], tuple(got["bounds"]), got["geometry"]) == (
                p.unit,
                p.bounds,
                p.geometry,
            )
        assert entry["default_free"] == list(DEFAULT_FREE[model])
    assert info["limits"]["wavelengths"] == _invert.MAX_FIT_WAVELENGTHS
    assert info["limits"]["free"] == _invert.MAX_FREE
    assert info["limits"]["starts"] == 1
    assert info["unavailable"] is None


def test_a_fit_to_lopex_soybean_recovers_its_contents_with_uncertainties(server):
    t0 = time.monotonic()
    fit = _fit(server, SOY_FIT)
    print(f"fit of LOPEX93 soybean, 106 wavelengths: {time.monotonic() - t0:.2f} s")
    assert fit["model"] == "abmb" and fit["free"] == list(DEFAULT_FREE["abmb"])
    assert fit["converged"] and fit["status"] > 0
    assert fit["name"] == "LOPEX93 soybean 0116"
    values, sd = fit["values"], fit["uncertainty"]
    # LOPEX93 soybean: a green leaf, ~40 ug/cm^2 of chlorophyll, ~0.008 cm of water.
    assert 25 < values["chlorophyll_ab_ug_cm2"] < 55
    assert 0.005 < values["water_cm"] < 0.012
    assert 0.0005 < values["dry_matter_g_cm2"] < 0.005
    # One standard deviation each: a few percent for chlorophyll, water and dry
    # matter; carotenoids, which chlorophyll's absorption hides, much less certain.
    for k in ("chlorophyll_ab_ug_cm2", "water_cm", "dry_matter_g_cm2"):
        assert 0 < sd[k] < 0.1 * values[k], k
    assert 0 < sd["carotenoids_ug_cm2"] < 10
    assert fit["rms"]["reflectance"] < 0.03 and fit["rms"]["transmittance"] < 0.03
    rows = {p["key"]: p for p in fit["parameters"]}
    assert list(rows) == fit["free"]
    assert (
        rows["water_cm"]["unit"] == "cm"
        and rows["water_cm"]["value"] == values["water_cm"]
    )
    assert rows["water_cm"]["uncertainty"] == sd["water_cm"]
    assert not any(p["at_bound"] for p in rows.values())
    res = fit["results"][0]
    assert res["side"] == "adaxial"
    assert res["wavelength_nm"] == [400.0 + 20 * i for i in range(106)]
    # The fit is phyllo.invert's of the same measured spectrum and start.
    m = lopex("soybean")
    own = phyllo.invert(
        m, start="soybean-0219", wavelengths_nm=res["wavelength_nm"], starts=1
    )
    for k in fit["free"]:
        assert values[k] == pytest.approx(own.values[k], rel=1e-9)
        assert sd[k] == pytest.approx(own.uncertainty[k], rel=1e-6)
    # The fitted leaf, as the page's sliders take it, draws the fitted spectrum.
    assert phyllo.Leaf(**fit["leaf"]) == own.leaf
    spec = json.loads(
        request(
            server,
            "POST",
            "/api/spectrum",
            {"leaf": fit["leaf"], "wavelengths": res["wavelength_nm"]},
        )[2]
    )["results"][0]
    assert spec["reflectance"] == pytest.approx(res["reflectance"], abs=1e-6)
    assert spec["transmittance"] == pytest.approx(res["transmittance"], abs=1e-6)


def test_the_default_fit_wavelengths_are_the_models_grid_thinned(server):
    fit = _fit(server, {"measured": "soybean", "preset": "soybean-1997"})
    w = fit["results"][0]["wavelength_nm"]
    assert (w[0], w[-1], w[1] - w[0], len(w)) == (400.0, 700.0, 2.0, 151)
    assert fit["free"] == ["chlorophyll_ug_cm2", "carotenoids_ug_cm2"]
    assert 30 < fit["values"]["chlorophyll_ug_cm2"] < 60
    leaf = phyllo.Leaf.preset("soybean-0219")
    m = json.loads(request(server, "GET", "/api/measured/soybean")[2])
    w = _invert.fit_wavelengths(
        measured_spectrum(m["wavelength_nm"], m["reflectance"]), leaf, None
    )
    assert (w[0], w[-1], w[1] - w[0], len(w)) == (400.0, 2500.0, 10.0, 211)


def _soybean_rows(step=5, hi=700):
    m = serve_measured("soybean")
    keep = [
        i for i, x in enumerate(m["wavelength_nm"]) if x <= hi and (x - 400) % step == 0
    ]
    return {k: [m[k][i] for i in keep] for k in ("wavelength_nm", "reflectance")}


def test_an_uploaded_spectrum_and_csv_file_are_fitted_alike(server):
    """R alone, as arrays and as a CSV file's text: the same fit, the same as
    phyllo.invert's of those arrays; the file's name in the answer is its last
    part only."""
    rows = _soybean_rows()
    body = {"preset": "soybean-1997", "free": ["chlorophyll_ug_cm2", "ob"]}
    arrays = _fit(server, {**body, "spectrum": rows})
    csv = "# R of LOPEX93 soybean\nwavelength_nm,reflectance\n" + "".join(
        f"{w!r},{r!r}\n" for w, r in zip(rows["wavelength_nm"], rows["reflectance"])
    )
    text = _fit(server, {**body, "csv": csv, "filename": "C:\\data\\soy.csv"})
    assert (arrays["name"], text["name"]) == ("spectrum", "soy.csv")
    assert text["values"] == arrays["values"]
    assert text["uncertainty"] == arrays["uncertainty"]
    assert arrays["rms"]["transmittance"] is None
    res = arrays["results"][0]
    assert res["wavelength_nm"] == rows["wavelength_nm"]
    assert res["measured_reflectance"] == rows["reflectance"]
    assert res["measured_transmittance"] is None
    own = phyllo.invert(
        measured_spectrum(rows["wavelength_nm"], rows["reflectance"]),
        start="soybean-1997",
        free=["chlorophyll_ug_cm2", "ob"],
    )
    for k in ("chlorophyll_ug_cm2", "ob"):
        assert arrays["values"][k] == pytest.approx(own.values[k], rel=1e-9)
        assert arrays["uncertainty"][k] > 0


def test_a_fit_of_the_abaxial_side_at_another_incidence(server):
    body = {
        **SOY_FIT,
        "free": ["chlorophyll_ab_ug_cm2", "water_cm"],
        "side": "abaxial",
        "source": "collimated",
        "incidence": 30,
        "wavelengths": "400:2500:100",
    }
    fit = _fit(server, body)
    assert fit["results"][0]["side"] == "abaxial"
    own = phyllo.invert(
        lopex("soybean"),
        start="soybean-0219",
        free=body["free"],
        side="abaxial",
        source="collimated",
        incidence_deg=30,
        wavelengths_nm=fit["results"][0]["wavelength_nm"],
    )
    assert fit["values"]["water_cm"] == pytest.approx(own.values["water_cm"], rel=1e-9)


def _core(fn):
    return lambda: core_message(fn)


@pytest.mark.parametrize(
    "body, expected",
    [
        (
            {"preset": "soybean-0219"},
            (
                'invalid request: give the measured spectrum as exactly one of "measured" '
                '(a shipped spectrum\'s id), "spectrum" (an object of arrays wavelength_nm, '
                'reflectance and/or transmittance) and "csv" (a measured CSV file\'s text)'
            ),
        ),
        (
            {**SOY_FIT, "csv": "wavelength_nm,reflectance\n500,0.1\n"},
            (
                'invalid request: give the measured spectrum as exactly one of "measured" '
                '(a shipped spectrum\'s id), "spectrum" (an object of arrays wavelength_nm, '
                'reflectance and/or transmittance) and "csv" (a measured CSV file\'s text)'
            ),
        ),
        (
            {"measured": "soybean"},
            (
                'invalid request: give the leaf as exactly one of "preset" (a name) and '
                '"leaf" (an object of leaf-file keys with "model")'
            ),
        ),
        (
            {**SOY_FIT, "measured": "oak"},
            (
                'unknown measured spectrum: "oak" (allowed: 0141-0142, lettuce, soybean, '
                "tomato, walnut)"
            ),
        ),
        (
            {**SOY_FIT, "measured": 5},
            "invalid measured: 5 (allowed: a shipped spectrum's id, GET /api/measured)",
        ),
        (
            {**SOY_FIT, "filename": "a.csv"},
            'invalid filename: "a.csv" (allowed: only with "csv")',
        ),
        (
            {**SOY_FIT, "estimator": "analog"},
            (
                'invalid request key: "estimator" (allowed: measured, spectrum, csv, '
                "filename, columns, percent, leaf, preset, free, wavelengths, side, "
                "source, incidence)"
            ),
        ),
        (
            {"preset": "soybean-0219", "spectrum": [0.1, 0.2]},
            (
                "invalid spectrum: [0.1, 0.2] (allowed: an object of arrays wavelength_nm, "
                "reflectance, transmittance, weight)"
            ),
        ),
        (
            {"preset": "soybean-0219", "spectrum": {"wavelength_nm": [500], "r": [1]}},
            (
                'invalid spectrum: unknown key "r" (allowed: wavelength_nm, reflectance, '
                "transmittance, weight)"
            ),
        ),
        (
            {"preset": "soybean-0219", "spectrum": {"reflectance": [0.1]}},
            (
                "invalid spectrum: no wavelength_nm (allowed: an object of arrays "
                "wavelength_nm and reflectance and/or transmittance)"
            ),
        ),
        (
            {"preset": "soybean-0219", "spectrum": {"wavelength_nm": [500, 600]}},
            _core(lambda: measured_spectrum([500, 600], name="spectrum")),
        ),
        (
            {
                "preset": "soybean-0219",
                "spectrum": {"wavelength_nm": [500, 600], "reflectance": [0.1, 1.5]},
            },
            "invalid reflectance: 1.5 at 600 nm (allowed: a fraction in [0, 1])",
        ),
        (
            {
                "preset": "soybean-0219",
                "spectrum": {"wavelength_nm": [600, 500], "transmittance": [0.1, 0.2]},
            },
            "invalid wavelength_nm: 500 after 600 (allowed: increasing wavelengths)",
        ),
        (
            {
                "preset": "soybean-0219",
                "spectrum": {"wavelength_nm": [500, 600], "reflectance": ["a", 0.1]},
            },
            "invalid reflectance: not numbers (allowed: numbers)",
        ),
        (
            {
                "preset": "soybean-1997",
                "spectrum": {"wavelength_nm": [300, 350], "reflectance": [0.1, 0.1]},
            },
            (
                "invalid wavelengths: none of the measured 300-350 nm lies in 400-700 nm, "
                'the abm97 model\'s grid (allowed: name them in "wavelengths")'
            ),
        ),
        (
            {
                "preset": "soybean-0219",
                "csv": "wavelength_nm,ref\n500,0.1\n",
                "filename": "/home/me/leaf.csv",
            },
            # The reader's message, its mapping hint in the API's words.
            lambda: core_message(
                lambda: parse_measured("wavelength_nm,ref\n500,0.1\n", "leaf.csv")
            ).replace("columns={", '"columns": {'),
        ),
        (
            {"preset": "soybean-0219", "csv": "wavelength_nm,reflectance\n500,x\n"},
            'invalid reflectance: "x" on line 2 of upload (allowed: a number)',
        ),
        (
            {"preset": "soybean-0219", "csv": ["a"]},
            'invalid csv: ["a"] (allowed: the text of a measured CSV file)',
        ),
        (
            {**SOY_FIT, "free": ["chlorophyll_ug_cm2"]},
            _core(
                lambda: phyllo.invert(
                    "lopex:soybean", model="abmb", free=["chlorophyll_ug_cm2"]
                )
            ),
        ),
        (
            {**SOY_FIT, "free": []},
            _core(lambda: phyllo.invert("lopex:soybean", model="abmb", free=[])),
        ),
        (
            {**SOY_FIT, "free": [1, 2]},
            "invalid free: [1, 2] (allowed: a list of the fit's parameter keys)",
        ),
        (
            {**SOY_FIT, "free": "structure"},
            (
                "invalid free: 8 parameters (allowed: at most 6 a fit in phyllo serve; "
                "phyllo invert has no such bound)"
            ),
        ),
        (
            {**SOY_FIT, "wavelengths": "400:2500:1"},
            (
                'invalid wavelengths: "400:2500:1" (allowed: at most 211 wavelengths a fit '
                "in phyllo serve; 2101 asked)"
            ),
        ),
        (
            {**SOY_FIT, "wavelengths": list(range(400, 700))},
            (
                "invalid wavelengths: [400, 401, 402, 403, 404, 405, 406, 407, 408, 409, 410, "
                "411, 412, 413, 414, 4... (allowed: at most 211 wavelengths a fit in phyllo serve; "
                "300 asked)"
            ),
        ),
        (
            {**SOY_FIT, "wavelengths": "400:700:x"},
            (
                'invalid wavelengths: "400:700:x" (allowed: START:END:STEP in nm, end '
                "included, a list 450,550, a number or a list of numbers)"
            ),
        ),
        (
            {**SOY_FIT, "wavelengths": [400.5, 500]},
            (
                "invalid wavelengths_nm: 400.5 (allowed: wavelengths of the measured "
                "spectrum LOPEX93 soybean 0116, 400-2500 nm)"
            ),
        ),
        (
            {**SOY_FIT, "side": "both"},
            (
                "invalid side: both (measured LOPEX93 soybean 0116 has only the "
                "adaxial face; allowed: adaxial)"
            ),
        ),
        (
            {**SOY_FIT, "side": "up"},
            "invalid side: 'up' (allowed: adaxial, abaxial, both)",
        ),
        (
            {**SOY_FIT, "side": 5},
            "invalid side: 5 (allowed: adaxial, abaxial, both)",
        ),
        (
            {**SOY_FIT, "source": "laser"},
            'invalid source: "laser" (allowed: disk or collimated)',
        ),
        (
            {**SOY_FIT, "incidence": 90},
            "invalid incidence_deg: 90 (allowed: a finite number >= 0 and < 90)",
        ),
        (
            {**SOY_FIT, "incidence": "8"},
            'invalid incidence: "8" (allowed: degrees, a number)',
        ),
        (
            {"measured": "soybean", "leaf": {"model": "abmb", "thickness_m": -1}},
            _core(lambda: phyllo.Leaf(model="abmb", thickness_m=-1)),
        ),
    ],
)
def test_bad_fit_input_is_400_naming_the_field(server, body, expected):
    message = expected() if callable(expected) else expected
    assert error_of(server, "POST", "/api/invert", body) == (400, message)


def test_no_fit_input_is_a_500(server):
    """Odd values in every key: each answer is 200 or 400 with one line."""
    odd = [None, True, -1, 0, 1e308, "", "x", [], [None], {}, {"a": 1}, "NaN", 2**70]
    base = {**SOY_FIT, "free": ["water_cm"], "wavelengths": "400:2500:200"}
    for key in ("measured", "spectrum", "csv", "free", "wavelengths", "side"):
        for v in odd:
            body = {**base, key: v}
            if key in ("spectrum", "csv"):
                del body["measured"]
            status, _, data = request(server, "POST", "/api/invert", body)
            assert status in (200, 400), (key, v, status, data)
            if status == 400:
                message = json.loads(data)["error"]
                assert message and "\n" not in message
    for key in ("source", "incidence", "filename", "preset"):
        for v in odd:
            status, _, data = request(server, "POST", "/api/invert", {**base, key: v})
            assert status in (200, 400), (key, v, status, data)


def test_a_fit_body_over_the_bound_is_413(server):
    from phyllo.serve._guard import MAX_BODY_BYTES

    csv = "wavelength_nm,reflectance\n" + "500,0.1\n" * (MAX_BODY_BYTES // 8)
    body = json.dumps({"preset": "soybean-0219", "csv": csv}).encode()
    status, message = error_of(
        server,
        "POST",
        "/api/invert",
        raw=body,
        headers={"content-type": "application/json"},
    )
    assert (status, message) == (
        413,
        (
            f"invalid request body: {len(body)} bytes (allowed: at most {MAX_BODY_BYTES} "
            "bytes)"
        ),
    )
    assert (
        request(server, "POST", "/api/invert", {**SOY_FIT, "free": ["water_cm"]})[0]
        == 200
    )


def test_a_fit_is_bounded_in_time(monkeypatch):
    """ABM-U (no depth table) at 211 wavelengths takes seconds: past the bound the
    worker is killed and replaced, and the next fit runs."""
    monkeypatch.setattr(_invert, "FIT_SECONDS", 0.5)
    app = create_app()
    slow = json.dumps({"measured": "0141-0142", "preset": "corn-0141"}).encode()
    try:
        t0 = time.monotonic()
        status, data = anyio.run(_asgi, app, "POST", "/api/invert", slow)
        assert time.monotonic() - t0 < 10
        assert (status, json.loads(data)["error"]) == (
            400,
            (
                "invert: the fit ran past 0.5 s, the bound of phyllo serve (free lobe "
                "exponents, ABM-U and many wavelengths make it slow; phyllo invert has no "
                "bound)"
            ),
        )
        assert app.explorer.solver.replaced == 1
        assert app.explorer.fits == 0
    finally:
        app.explorer.solver.close()


def test_a_fit_stops_when_its_client_goes_away(server):
    """The page's Stop button drops the request: the worker is killed, the fit no
    longer counts, and the next fit runs."""
    before = json.loads(request(server, "GET", "/api/status")[2])["solver"]["replaced"]
    status = _post_and_leave(
        server, "/api/invert", {"measured": "0141-0142", "preset": "corn-0141"}, before
    )
    assert status["solver"]["replaced"] == before + 1 and status["fits"] == 0
    assert (
        request(server, "POST", "/api/invert", {**SOY_FIT, "free": ["water_cm"]})[0]
        == 200
    )


def test_too_many_fits_at_once_are_429(monkeypatch):
    monkeypatch.setattr(_invert, "MAX_FITS", 0)
    body = json.dumps(SOY_FIT).encode()
    status, data = anyio.run(_asgi, create_app(), "POST", "/api/invert", body)
    assert (status, json.loads(data)["error"]) == (
        429,
        "too many fits running (allowed: 0 at once): try again when one has ended",
    )


def test_a_fit_without_scipy_is_501(monkeypatch):
    monkeypatch.setattr(_invert.importlib.util, "find_spec", lambda name, *a: None)
    app = create_app()
    info = anyio.run(_asgi, app, "GET", "/api/invert")
    assert json.loads(info[1])["unavailable"] == _invert.unavailable()
    body = json.dumps(SOY_FIT).encode()
    status, data = anyio.run(_asgi, app, "POST", "/api/invert", body)
    assert (status, json.loads(data)["error"]) == (
        501,
        (
            "invert: phyllo.invert needs scipy, which this installation lacks (pip install "
            "'phyllo[invert]')"
        ),
    )


def test_a_worker_past_its_memory_bound_is_replaced_after_its_answer(monkeypatch):
    monkeypatch.setattr(_solver, "RETIRE_MIB", 0)
    app = create_app()
    ok = json.dumps({"preset": "soybean-1997"}).encode()
    try:
        for n in (1, 2):
            assert anyio.run(_asgi, app, "POST", "/api/spectrum", ok)[0] == 200
            assert app.explorer.solver.replaced == n
    finally:
        app.explorer.solver.close()
