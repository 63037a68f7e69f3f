"""phyllo.canopy: phyllo's leaves through 4SAIL (prosail.run_sail), the glue checked
against prosail called directly, and the command line's refusals."""

import json
import subprocess
import sys

import numpy as np
import pytest

import phyllo

prosail = pytest.importorskip("prosail")

from phyllo.canopy import SAIL_GRID_NM, main, read_soil_csv, sail

CANOPY = {
    "lai": 3.0,
    "lidfa": 57.0,
    "hspot": 0.01,
    "tts": 30.0,
    "tto": 10.0,
    "psi": 45.0,
}

#: PROSPECT-D's parameters for the PROSAIL checks: N, Cab, Car, Cbrown, Cw, Cm.
PROSPECT = (1.5, 40.0, 8.0, 0.0, 0.01, 0.009)


@pytest.fixture(scope="module")
def soybean_0219():
    return phyllo.Leaf.preset("soybean-0219")


@pytest.fixture(scope="module")
def soybean_0219_both(soybean_0219):
    """Both sides on 4SAIL's grid, exact estimator: what sail() must hand over."""
    return phyllo.spectrum(
        soybean_0219, side="both", wavelengths_nm=SAIL_GRID_NM, estimator="exact"
    )


def _direct(r, t, factor="SDR", **kw):
    p = {**CANOPY, **kw}
    return prosail.run_sail(
        r,
        t,
        p["lai"],
        p["lidfa"],
        p["hspot"],
        p["tts"],
        p["tto"],
        p["psi"],
        typelidf=p.get("typelidf", 2),
        lidfb=p.get("lidfb", 0.0),
        factor=factor,
        rsoil=p.get("rsoil", 1.0),
        psoil=p.get("psoil", 1.0),
    )


@pytest.mark.parametrize("factor", ["SDR", "BHR", "DHR", "HDR"])
def test_canopy_equals_run_sail_called_with_phyllos_spectra(
    soybean_0219, soybean_0219_both, factor
):
    s = soybean_0219_both["adaxial"]
    got = sail(soybean_0219, factor=factor, **CANOPY)
    assert np.array_equal(got.wavelength_nm, SAIL_GRID_NM)
    assert np.array_equal(got.leaf_reflectance, s.reflectance)
    assert np.array_equal(got.leaf_transmittance, s.transmittance)
    assert np.array_equal(got[factor], _direct(s.reflectance, s.transmittance, factor))


def test_wet_soil_and_bimodal_leaf_angles_equal_run_sail(
    soybean_0219, soybean_0219_both
):
    s = soybean_0219_both["abaxial"]
    kw = {"typelidf": 1, "lidfa": -0.35, "lidfb": -0.15, "lai": 1.2}
    got = sail(
        soybean_0219,
        leaf_sides="abaxial",
        soil="wet",
        factor=["SDR", "BHR"],
        **{**CANOPY, **kw},
    )
    assert list(got.factors) == ["SDR", "BHR"]
    for factor in ("SDR", "BHR"):
        want = _direct(s.reflectance, s.transmittance, factor, psoil=0.0, **kw)
        assert np.array_equal(got[factor], want)


def test_mean_leaf_sides_hands_over_the_mean_of_both_faces(
    soybean_0219, soybean_0219_both
):
    a, b = soybean_0219_both["adaxial"], soybean_0219_both["abaxial"]
    got = sail(soybean_0219, leaf_sides="mean", **CANOPY)
    assert np.array_equal(got.leaf_reflectance, 0.5 * (a.reflectance + b.reflectance))
    assert np.array_equal(
        got.leaf_transmittance, 0.5 * (a.transmittance + b.transmittance)
    )
    assert got.parameters["leaf_sides"] == "mean"


def test_a_dorsiventral_leaf_hands_over_the_face_the_canopy_sees():
    """phyllo's two-face model: its adaxial face (or the mean of its two, which
    differ) through 4SAIL, as prosail called with them."""
    leaf = phyllo.Leaf.preset("soybean-0219-dorsiventral")
    both = phyllo.spectrum(
        leaf, side="both", wavelengths_nm=SAIL_GRID_NM, estimator="exact"
    )
    a, b = both["adaxial"], both["abaxial"]
    assert np.max(np.abs(a.reflectance - b.reflectance)) > 0.01
    got = sail(leaf, **CANOPY)
    assert np.array_equal(got.leaf_reflectance, a.reflectance)
    assert np.array_equal(got["SDR"], _direct(a.reflectance, a.transmittance))
    mean = sail(leaf, leaf_sides="mean", **CANOPY)
    r, t = (
        0.5 * (a.reflectance + b.reflectance),
        0.5 * (a.transmittance + b.transmittance),
    )
    assert np.array_equal(mean["SDR"], _direct(r, t))


def test_a_measured_spectrum_is_handed_over_as_it_is(soybean_0219_both):
    got = sail(soybean_0219_both, leaf_sides="abaxial", **CANOPY)
    s = soybean_0219_both["abaxial"]
    assert np.array_equal(got.leaf_reflectance, s.reflectance)
    assert np.array_equal(got["SDR"], _direct(s.reflectance, s.transmittance))


@pytest.mark.parametrize("factor", ["SDR", "BHR", "DHR", "HDR"])
def test_prospect_d_leaf_through_the_glue_reproduces_run_prosail(factor):
    wv, r, t = prosail.run_prospect(*PROSPECT, prospect_version="D")
    got = sail(leaf_spectrum=(wv, r, t), factor=factor, **CANOPY)
    want = prosail.run_prosail(
        *PROSPECT,
        CANOPY["lai"],
        CANOPY["lidfa"],
        CANOPY["hspot"],
        CANOPY["tts"],
        CANOPY["tto"],
        CANOPY["psi"],
        prospect_version="D",
        typelidf=2,
        lidfb=0.0,
        factor=factor,
        rsoil=1.0,
        psoil=1.0,
    )
    assert np.array_equal(got[factor], want)
    assert got.parameters["leaf_sides"] is None


def test_prospect_d_leaf_on_wet_soil_reproduces_run_prosail():
    wv, r, t = prosail.run_prospect(*PROSPECT, prospect_version="D")
    got = sail(leaf_spectrum=(wv, r, t), soil="wet", lai=0.5, tts=55.0, tto=20.0)
    want = prosail.run_prosail(
        *PROSPECT, 0.5, 57.0, 0.01, 55.0, 20.0, 0.0, prospect_version="D",
        rsoil=1.0, psoil=0.0,
    )  # fmt: skip
    assert np.array_equal(got["SDR"], want)


def test_a_soil_file_on_the_grid_is_the_soil_itself(tmp_path):
    dry = prosail.spectral_lib.soil.rsoil1
    path = tmp_path / "soil.csv"
    rows = "\n".join(f"{w:g},{float(v)!r}" for w, v in zip(SAIL_GRID_NM, dry))
    path.write_text("wavelength_nm,reflectance\n" + rows + "\n")
    wv, r, t = prosail.run_prospect(*PROSPECT, prospect_version="D")
    from_file = sail(leaf_spectrum=(wv, r, t), soil=path, **CANOPY)
    named = sail(leaf_spectrum=(wv, r, t), soil="dry", **CANOPY)
    assert np.array_equal(from_file.soil_reflectance, dry)
    assert np.array_equal(from_file["SDR"], named["SDR"])
    _, s = read_soil_csv(path)
    assert np.array_equal(s, dry)


def test_lai_zero_sees_the_soil():
    wv, r, t = prosail.run_prospect(*PROSPECT, prospect_version="D")
    got = sail(leaf_spectrum=(wv, r, t), lai=0.0, factor=["SDR", "BHR"])
    assert np.array_equal(got["SDR"], prosail.spectral_lib.soil.rsoil1)
    assert np.array_equal(got["BHR"], prosail.spectral_lib.soil.rsoil1)


def test_abm97_leaf_gets_the_visible_part_of_the_grid():
    got = sail(phyllo.Leaf.preset("soybean-1997"), lai=3.0)
    assert got.wavelength_nm[0] == 400.0 and got.wavelength_nm[-1] == 700.0
    assert np.all(np.diff(got.wavelength_nm) == 1.0)
    assert np.all(np.isfinite(got["SDR"])) and np.all(got["SDR"] > 0)
    # The same values as 4SAIL on the whole grid, wavelength by wavelength.
    soil = prosail.spectral_lib.soil.rsoil1[:301]
    want = prosail.run_sail(
        got.leaf_reflectance, got.leaf_transmittance, 3.0, 57.0, 0.01, 30.0, 0.0, 0.0,
        rsoil0=soil,
    )  # fmt: skip
    assert np.array_equal(got["SDR"], want)


def test_json_has_the_issues_layout(soybean_0219):
    from phyllo.bands import bands

    got = sail(soybean_0219, **CANOPY)
    obj = json.loads(json.dumps(got.to_json(bands(got, "sentinel2a"))))
    assert {"leaf", "canopy_parameters", "leaf_spectrum", "canopy", "bands"} <= set(obj)
    assert obj["leaf"]["model"] == "abmb"
    assert set(obj["leaf_spectrum"]) == {
        "wavelength_nm",
        "reflectance",
        "transmittance",
    }
    assert obj["leaf_spectrum"]["reflectance"] == got.leaf_reflectance.tolist()
    assert obj["canopy"]["SDR"] == got["SDR"].tolist()
    assert obj["canopy_parameters"]["lai"] == 3.0
    assert obj["bands"]["sensor"] == "sentinel2a" and len(obj["bands"]["SDR"]) == 13
    assert obj["bands"]["names"][8] == "B8A"


def test_csv_and_plot_are_written_atomically(soybean_0219, tmp_path):
    got = sail(soybean_0219, factor="SDR,HDR", **CANOPY)
    text = got.to_csv(tmp_path / "c.csv")
    head = text.splitlines()[0].split(",")
    assert head == [
        "wavelength_nm", "SDR", "HDR", "leaf_reflectance", "leaf_transmittance",
        "soil_reflectance",
    ]  # fmt: skip
    table = np.loadtxt(tmp_path / "c.csv", delimiter=",", skiprows=1)
    assert np.array_equal(table[:, 1], got["SDR"])  # full precision
    got.plot(tmp_path / "c.png", bands=got.bands("landsat8"))
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.csv", "c.png"]


def _leaf_spectrum():
    wv, r, t = prosail.run_prospect(*PROSPECT, prospect_version="D")
    return wv, r, t


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"lai": -1.0}, "lai"),
        ({"lai": float("nan")}, "lai"),
        ({"tts": 90.0}, "tts"),
        ({"tto": -5.0}, "tto"),
        ({"psi": 361.0}, "psi"),
        ({"lidfa": 95.0}, "lidfa"),
        ({"typelidf": 1, "lidfa": 0.8, "lidfb": 0.5}, "lidfa, lidfb"),
        ({"typelidf": 3}, "typelidf"),
        ({"hspot": -0.1}, "hspot"),
        ({"factor": "XYZ"}, "factor"),
        ({"soil": "sand"}, "soil file sand"),
        ({"soil": np.ones(7)}, "soil"),
        ({"soil": np.full(2101, 1.5)}, "soil"),
        ({"leaf_sides": "mean"}, "leaf_sides"),
    ],
)
def test_bad_input_raises_one_line_naming_the_field(kwargs, field):
    kw = {"lai": 3.0, **kwargs}
    with pytest.raises(ValueError, match=r"^invalid ") as e:
        sail(leaf_spectrum=_leaf_spectrum(), **kw)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"invalid {field}")
    assert "allowed" in msg or "cannot read" in msg


def test_bad_leaf_input_raises_one_line(soybean_0219, tmp_path):
    wv, r, t = _leaf_spectrum()
    cases = [
        ({"leaf": soybean_0219, "leaf_sides": "top"}, "invalid leaf_sides"),
        ({"leaf": "soybean-0219"}, "invalid leaf"),
        ({"leaf_spectrum": (wv, r, 1.0 - r)}, "invalid leaf spectrum"),
        ({"leaf_spectrum": (wv[:5], r, t)}, "invalid leaf_spectrum"),
        ({"leaf_spectrum": (wv - 3000, r, t)}, "invalid leaf_spectrum"),
        ({}, "invalid leaf"),
    ]
    bad_soil = tmp_path / "soil.csv"
    bad_soil.write_text("wavelength_nm,reflectance\n400,0.2\n450,0.3,0.1\n")
    cases.append(({"leaf_spectrum": (wv, r, t), "soil": bad_soil}, "invalid soil file"))
    short_soil = tmp_path / "short.csv"
    short_soil.write_text("400,0.2\n800,0.3\n")
    cases.append(
        ({"leaf_spectrum": (wv, r, t), "soil": short_soil}, "invalid soil file")
    )
    for kwargs, start in cases:
        with pytest.raises(ValueError) as e:
            sail(lai=3.0, **kwargs)
        assert str(e.value).startswith(start) and "\n" not in str(e.value), kwargs


def _cli(*args, cwd):
    return subprocess.run(
        [sys.executable, "-m", "phyllo.canopy", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        check=False,
    )


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--preset", "soybean-0219", "--lai", "-1"], "--lai"),
        (
            ["--preset", "soybean-0219", "--lai", "3", "--sun-zenith", "90"],
            "--sun-zenith",
        ),
        (["--preset", "soybean-0219", "--lai", "3", "--bands", "spot9"], "--bands"),
        (["--preset", "soybean-0219", "--lai", "3", "--soil", "soil.txt"], "soil.txt"),
        (["--preset", "soybean-1997", "--lai", "3", "--bands", "sentinel2a"], "B5"),
        (["--preset", "no-such-leaf", "--lai", "3"], "no-such-leaf"),
        (["--preset", "soybean-0219"], "--lai"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2_and_writes_nothing(args, needle, tmp_path):
    (tmp_path / "soil.txt").write_text("not a spectrum\n")
    r = _cli(
        *args, "--out", "c.json", "--plot", "c.png", "--format", "json", cwd=tmp_path
    )
    assert r.returncode == 2, r.stderr
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert lines[0].startswith("phyllo canopy: ")
    assert r.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["soil.txt"]


def test_cli_writes_json_and_plot(tmp_path):
    r = _cli(
        "--preset", "corn-0141", "--lai", "2", "--factor", "SDR,DHR",
        "--leaf-sides", "mean", "--bands", "sentinel2b", "--format", "json",
        "--out", "c.json", "--plot", "c.png", cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    obj = json.loads((tmp_path / "c.json").read_text())
    assert obj["canopy_parameters"]["leaf_sides"] == "mean"
    assert set(obj["canopy"]) == {"wavelength_nm", "SDR", "DHR"}
    assert obj["bands"]["sensor"] == "sentinel2b"
    assert len(obj["bands"]["DHR"]) == 13
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"


def test_main_prints_band_csv_to_stdout(capsys):
    assert main(["--preset", "soybean-0219", "--lai", "3", "--bands", "landsat9"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "sensor,band,centre_nm,fwhm_nm,SDR"
    assert len(out) == 10 and out[1].startswith("landsat9,B1,")


def test_the_json_text_reads_back_to_the_same_canopy(soybean_0219, tmp_path):
    got = sail(soybean_0219, factor="SDR,BHR", **CANOPY)
    got.save(tmp_path / "c.json")
    again = phyllo.CanopySpectrum.from_json((tmp_path / "c.json").read_text())
    assert list(again.factors) == ["SDR", "BHR"]
    assert np.array_equal(again["BHR"], got["BHR"])
    assert np.array_equal(again.soil_reflectance, got.soil_reflectance)
    assert again.leaf == got.leaf and again.instrument == got.instrument
    assert again.to_csv() == got.to_csv()
    with pytest.raises(ValueError, match="canopy_parameters"):
        phyllo.CanopySpectrum.from_json({"leaf": {}, "instrument": None})
