"""Exports for renderers without a plugin (phyllo.export, `phyllo export`): every file
written reads back to what was computed; the colours agree with the physics of the
spectra and with colour-science; bad input is refused with one line, exit code 2 and
no file."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import phyllo
from conftest import SOYBEAN_TOML
from phyllo import export as ex

pytest.importorskip("colour")

#: A small BDF table: three wavelengths, two incidences, coarse patches, few rays.
BDF_ARGS = {
    "bdf_wavelengths_nm": [450.0, 550.0, 650.0],
    "bdf_incidence_deg": [0.0, 45.0],
    "bdf_patches": "6x12",
    "bdf_rays": 2_000,
    "seed": 11,
}
SIDES_QUANTITIES = [
    (side, q)
    for side in ("adaxial", "abaxial")
    for q in ("reflectance", "transmittance")
]


@pytest.fixture(scope="module")
def exported(tmp_path_factory, soybean):
    """Everything exported for the soybean leaf: (directory, index)."""
    out = tmp_path_factory.mktemp("export") / "soy-out"
    index = ex.export(soybean, out, name="soy", **BDF_ARGS)
    return out, index


@pytest.fixture(scope="module")
def exact_spectrum(soybean):
    """The spectra the export computes: exact, both sides, the model's grid."""
    return phyllo.spectrum(soybean, side="both", estimator="exact")


@pytest.fixture(scope="module")
def table(soybean):
    """The BDF table the export computes (same seed, same numbers)."""
    return phyllo.Bsdf(
        soybean,
        wavelengths_nm=BDF_ARGS["bdf_wavelengths_nm"],
        incidence_deg=BDF_ARGS["bdf_incidence_deg"],
        patches=BDF_ARGS["bdf_patches"],
        rays=BDF_ARGS["bdf_rays"],
        seed=BDF_ARGS["seed"],
    ).table


def test_export_writes_the_files_its_index_lists_and_nothing_else(exported):
    out, index = exported
    listed = [f["file"] for f in index["files"]]
    assert sorted(p.name for p in out.iterdir()) == sorted([*listed, "index.json"])
    assert json.loads((out / "index.json").read_text()) == index
    assert set(listed) == {
        *(f"soy-{s}-{q}.spd" for s, q in SIDES_QUANTITIES),
        "soy-spectra.csv",
        "soy-spectra.json",
        "soy-pbrt.txt",
        "soy-colours.json",
        "soy-bdf.npz",
        "soy.glb",
        "soy-materials.gltf",
    }


@pytest.mark.parametrize("side, quantity", SIDES_QUANTITIES)
def test_pbrt_spectrum_files_read_back_exactly(
    exported, exact_spectrum, side, quantity
):
    out, _ = exported
    w, v = ex.read_pbrt_spectrum(out / f"soy-{side}-{quantity}.spd")
    s = exact_spectrum[side]
    want = getattr(s, quantity)
    # The samples at full precision, the end values held out to pbrt-v4's 360-830 nm.
    np.testing.assert_array_equal(w[1:-1], s.wavelength_nm)
    np.testing.assert_array_equal(v[1:-1], want)
    assert (w[0], v[0]) == (360.0, want[0])
    assert (w[-1], v[-1]) == (830.0, want[-1])


def _pbrt_read_float_file(text: str) -> list[float]:
    """pbrt-v4's ReadFloatFile (src/pbrt/util/file.cpp), character by character: a
    number starts with a digit, '.', '-' or '+' and ends at the first other
    character (a number at the very end of the file is lost); '#' starts a comment to
    the end of the line; anything else but white space is an error."""
    values, number, comment = [], "", False
    for c in text:
        if comment:
            comment = c != "\n"
        elif number:
            if c.isdigit() or c in ".eE-+":
                number += c
            else:
                assert len(number) < 32, number  # pbrt's buffer
                values.append(float(number))
                number = ""
        elif c.isdigit() or c in ".-+":
            number = c
        elif c == "#":
            comment = True
        else:
            assert c.isspace(), f"pbrt-v4 refuses the character {c!r}"
    return values


def test_pbrt_spectrum_file_is_what_pbrt_v4_reads(exported, exact_spectrum):
    out, _ = exported
    text = (out / "soy-adaxial-reflectance.spd").read_text(encoding="ascii")
    assert text.endswith("\n")
    comments = [line for line in text.splitlines() if line.startswith("#")]
    assert any("hemispherical reflectance" in line for line in comments)
    assert any("8 degrees" in line for line in comments)
    values = _pbrt_read_float_file(text)
    w, v = ex.read_pbrt_spectrum(out / "soy-adaxial-reflectance.spd")
    assert values == np.column_stack([w, v]).ravel().tolist()
    assert np.all(np.diff(w) > 0)  # pbrt-v4 refuses wavelengths that do not increase


def test_write_pbrt_spectrum_round_trips_any_double(tmp_path):
    rng = np.random.default_rng(5)
    w = np.cumsum(rng.uniform(0.1, 7.0, 50)) + 350.0
    v = rng.uniform(0.0, 1.0, 50) * 10.0 ** rng.integers(-12, 2, 50)
    path = tmp_path / "r.spd"
    ex.write_pbrt_spectrum(path, w, v, comment="two\nlines")
    back_w, back_v = ex.read_pbrt_spectrum(path)
    np.testing.assert_array_equal(back_w, w)
    np.testing.assert_array_equal(back_v, v)
    assert (
        _pbrt_read_float_file(path.read_text())
        == np.column_stack([w, v]).ravel().tolist()
    )
    assert [p.name for p in tmp_path.iterdir()] == ["r.spd"]  # no temporary left


@pytest.mark.parametrize(
    "w, v, words",
    [
        ([500.0, 400.0], [0.1, 0.2], ["wavelengths_nm", "strictly increasing"]),
        ([400.0, 500.0], [0.1, float("nan")], ["values", "nan"]),
        ([400.0, 500.0], [0.1], ["values", "one per wavelength"]),
    ],
)
def test_write_pbrt_spectrum_refuses_what_pbrt_cannot_read(tmp_path, w, v, words):
    with pytest.raises(ValueError) as e:
        ex.write_pbrt_spectrum(tmp_path / "x.spd", w, v)
    assert all(word in str(e.value) for word in words) and "\n" not in str(e.value)
    assert list(tmp_path.iterdir()) == []


def test_spectra_csv_reads_back_exactly(exported, exact_spectrum):
    out, _ = exported
    with open(out / "soy-spectra.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(ex.CSV_COLUMNS)
    a = exact_spectrum["adaxial"]
    assert len(rows) == len(a)
    got = {c: np.array([float(r[c]) for r in rows]) for c in ex.CSV_COLUMNS}
    np.testing.assert_array_equal(got["wavelength_nm"], a.wavelength_nm)
    for side in ("adaxial", "abaxial"):
        s = exact_spectrum[side]
        for q in ("reflectance", "reflectance_se", "transmittance", "transmittance_se"):
            np.testing.assert_array_equal(got[f"{side}_{q}"], getattr(s, q))


def test_spectra_json_reads_back_as_a_spectrum(exported, exact_spectrum):
    out, _ = exported
    obj = json.loads((out / "soy-spectra.json").read_text())
    assert "hemispherical" in obj["description"] and "8 degrees" in obj["description"]
    assert obj["instrument"]["source"] == "disk"
    assert obj["instrument"]["incidence_deg"] == 8.0
    assert obj["instrument"]["estimator"] == "exact"
    back = phyllo.Spectrum.from_json(obj)
    assert back.leaf == exact_spectrum.leaf
    for side in ("adaxial", "abaxial"):
        for f in ("wavelength_nm", "reflectance", "transmittance", "transmittance_se"):
            np.testing.assert_array_equal(
                getattr(back[side], f), getattr(exact_spectrum[side], f)
            )


def test_pbrt_snippet_names_the_spd_files_it_uses(exported):
    out, _ = exported
    text = (out / "soy-pbrt.txt").read_text()
    assert text.count('"string type" "diffusetransmission"') == 2
    for side, q in SIDES_QUANTITIES:
        name = f"soy-{side}-{q}.spd"
        assert f'"spectrum {q}" "{name}"' in text and (out / name).is_file()


def test_colours_json_reads_back_exactly(exported, exact_spectrum):
    out, _ = exported
    obj = json.loads((out / "soy-colours.json").read_text())
    want = ex.srgb_colours(exact_spectrum)
    for name in ("colorimetry", "front", "back", "transmission"):
        assert obj[name] == want[name]
    assert obj["colorimetry"]["illuminant"] == "CIE D65"
    assert obj["colorimetry"]["observer"] == "CIE 1931 2 Degree Standard Observer"
    assert "extrapolation" in obj["colorimetry"]
    for c in ("front", "back", "transmission"):
        eight = obj[c]["srgb_8bit"]
        assert obj[c]["hex"] == "#" + "".join(f"{x:02x}" for x in eight)
        assert eight == [round(x * 255) for x in obj[c]["srgb"]]


def test_soybean_front_and_transmission_are_green(exact_spectrum):
    # The physics first: chlorophyll absorbs blue and red, so both R and T of the
    # face peak in the green.
    s = exact_spectrum["adaxial"]
    at = {w: i for i, w in enumerate(s.wavelength_nm)}
    for q in (s.reflectance, s.transmittance):
        assert q[at[550.0]] > q[at[450.0]] and q[at[550.0]] > q[at[650.0]]
    colours = ex.srgb_colours(exact_spectrum)
    for name in ("front", "transmission"):
        r, g, b = colours[name]["srgb_linear"]
        assert g > r and g > b, (name, colours[name])
        assert not colours[name]["clipped"]


def test_soybean_back_is_brighter_and_paler_than_the_front(exact_spectrum):
    # The physics first: with the back toward the light the leaf reflects more at
    # every wavelength (0.10-0.12 more, nearly flat; the paper's Figure 6): light
    # entering from the back crosses the clear abaxial epidermis and air spaces, and
    # the mesophyll's wall (interface 2 of the abm97 stack) reflects part of it
    # before it reaches the pigmented mesophyll under the face. So the back must be
    # brighter, and its colour nearer to the white.
    face, back = exact_spectrum["adaxial"], exact_spectrum["abaxial"]
    extra = back.reflectance - face.reflectance
    assert np.all(extra > 0.09)
    colours = ex.srgb_colours(exact_spectrum)
    y_front, y_back = colours["front"]["xyz"][1], colours["back"]["xyz"][1]
    assert y_back > 1.5 * y_front

    def off_white(xyz):
        x, y = xyz[0] / sum(xyz), xyz[1] / sum(xyz)
        return np.hypot(x - 0.3127, y - 0.3290)  # D65's chromaticity

    assert off_white(colours["back"]["xyz"]) < 0.5 * off_white(colours["front"]["xyz"])


@pytest.mark.parametrize("value", [0.5, 0.2])
def test_a_flat_spectrum_is_a_neutral_grey(value):
    import colour

    w = np.arange(400.0, 701.0, 5.0)
    c = ex.srgb_colour(w, np.full(w.shape, value))
    # Independently of srgb_colour: a flat reflectance has the illuminant's
    # chromaticity and Y equal to its value; D65 is sRGB's white.
    d65_xy = colour.CCS_ILLUMINANTS[ex.OBSERVER]["D65"]
    want_xyz = colour.xyY_to_XYZ([*d65_xy, value])
    np.testing.assert_allclose(c["xyz"], want_xyz, atol=2e-4)
    assert c["xyz"][1] == pytest.approx(value, abs=1e-12)
    np.testing.assert_allclose(c["srgb_linear"], [value] * 3, atol=3e-4)
    encoded = colour.models.eotf_inverse_sRGB(value)
    np.testing.assert_allclose(c["srgb"], [encoded] * 3, atol=3e-4)
    # Held constant beyond 400-700 nm: the same as a spectrum covering 360-780 nm.
    wide = np.arange(360.0, 781.0, 1.0)
    np.testing.assert_allclose(
        ex.srgb_colour(wide, np.full(wide.shape, value))["xyz"], c["xyz"], rtol=1e-12
    )


@pytest.mark.parametrize(
    "w", [[450.0, 550.0, 650.0], [400.0, 550.0, 700.0], np.arange(420.0, 701.0, 5.0)]
)
def test_colours_refuse_a_spectrum_that_misses_the_visible(w):
    with pytest.raises(ValueError, match="400-700 nm"):
        ex.srgb_colour(w, np.full(len(w), 0.5))


def test_bdf_npz_reads_back_exactly(exported, table):
    out, _ = exported
    back = ex.read_bdf_npz(out / "soy-bdf.npz")
    assert isinstance(back, phyllo.BsdfTable) and back == table
    for name in ex.BDF_AXES:
        a, b = getattr(table, name), getattr(back, name)
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(b, a)
    assert (back.leaf, back.rays, back.seed) == (table.leaf, table.rays, table.seed)
    with np.load(out / "soy-bdf.npz", allow_pickle=False) as z:  # no pickles inside
        meta = json.loads(str(z["metadata"]))
        assert z["side"].tolist() == ["adaxial", "abaxial"]
    assert meta["axes"]["brdf"] == ["side", "incidence", "theta", "phi", "wavelength"]
    assert meta["units"]["brdf"] == "1/sr" and meta["units"]["wavelengths_nm"] == "nm"
    assert meta["units"]["incidence_deg"] == "degree"


def test_a_bdf_read_back_evaluates_as_the_original(exported, soybean, table):
    out, _ = exported
    back = phyllo.Bsdf.from_table(soybean, ex.read_bdf_npz(out / "soy-bdf.npz"))
    original = phyllo.Bsdf.from_table(soybean, table)
    rng = np.random.default_rng(2)
    wi = rng.normal(size=(64, 3))
    wo = rng.normal(size=(64, 3))
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    w = [450.0, 500.0, 650.0]
    np.testing.assert_array_equal(back.eval(wi, wo, w), original.eval(wi, wo, w))
    np.testing.assert_array_equal(back.pdf(wi, wo), original.pdf(wi, wo))


def test_write_bdf_npz_refuses_a_table_of_wrong_shape(tmp_path, table):
    import dataclasses

    bad = dataclasses.replace(table, brdf=table.brdf[:, :1])
    with pytest.raises(ValueError, match="brdf"):
        ex.write_bdf_npz(tmp_path / "bad.npz", bad)
    assert list(tmp_path.iterdir()) == []


# --- the command line -------------------------------------------------------------


def _cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "phyllo.export", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        cwd=cwd,
    )


def test_cli_help_gives_the_units():
    r = _cli("--help")
    assert r.returncode == 0
    for word in ("--preset", "--leaf", "--wavelengths", "nm", "degrees", "--bdf-rays"):
        assert word in r.stdout


def test_cli_writes_what_the_functions_compute(tmp_path, soybean):
    out = tmp_path / "out"
    r = _cli(
        "--preset", "soybean-1997", "--out", str(out), "--what", "spectra,colours",
        "--wavelengths", "400:700:10",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    index = json.loads((out / "index.json").read_text())
    assert {f["file"] for f in index["files"]} == {
        p.name for p in out.iterdir() if p.name != "index.json"
    }
    spec = phyllo.spectrum(
        soybean, side="both", wavelengths_nm=np.arange(400.0, 701.0, 10.0),
        estimator="exact",
    )  # fmt: skip
    w, v = ex.read_pbrt_spectrum(out / "soybean-1997-abaxial-transmittance.spd")
    np.testing.assert_array_equal(w[1:-1], spec["abaxial"].wavelength_nm)
    np.testing.assert_array_equal(v[1:-1], spec["abaxial"].transmittance)
    colours = json.loads((out / "soybean-1997-colours.json").read_text())
    assert colours["front"] == ex.srgb_colours(spec)["front"]


def test_cli_writes_the_bdf_table_of_its_arguments(tmp_path, soybean):
    out = tmp_path / "out"
    r = _cli(
        "--preset", "soybean-1997", "--out", str(out), "--what", "bdf",
        "--bdf-wavelengths", "500:600:50", "--bdf-incidence", "0,60",
        "--bdf-patches", "4x8", "--bdf-rays", "1000", "--seed", "4",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == [
        "index.json",
        "soybean-1997-bdf.npz",
    ]
    want = phyllo.Bsdf(
        soybean, wavelengths_nm=[500.0, 550.0, 600.0], incidence_deg=[0.0, 60.0],
        patches="4x8", rays=1000, seed=4,
    ).table  # fmt: skip
    assert ex.read_bdf_npz(out / "soybean-1997-bdf.npz") == want


def test_cli_reads_a_leaf_file_like_phyllo_spectrum(tmp_path):
    leaf = tmp_path / "my-leaf.toml"
    leaf.write_text(SOYBEAN_TOML)
    out = tmp_path / "out"
    r = _cli("--leaf", str(leaf), "--out", str(out), "--what", "spectra")
    assert r.returncode == 0, r.stderr
    assert (out / "my-leaf-adaxial-reflectance.spd").is_file()


@pytest.mark.parametrize(
    "args, words",
    [
        (["--preset", "no-such-leaf"], ["no-such-leaf"]),
        (["--preset", "soybean-1997", "--wavelengths", "700:400:5"], ["wavelengths"]),
        (["--preset", "soybean-1997", "--wavelengths", "550,450"], ["increasing"]),
        (["--preset", "soybean-1997", "--wavelengths", "450,550,650"], ["400-700"]),
        (["--preset", "soybean-1997", "--what", "spectra,paint"], ["what", "paint"]),
        (["--preset", "soybean-1997", "--bdf-rays", "0"], ["bdf-rays", "0"]),
        (["--preset", "soybean-1997", "--model", "abmb"], ["--model"]),
        (["--preset", "soybean-1997", "--name", "../up"], ["name", "../up"]),
        (["--leaf", "no-such-file.toml"], ["no-such-file.toml"]),
        (["--preset", "soybean-1997", "--seed", "-1"], ["seed"]),
        (["--preset", "soybean-1997", "--bdf-patches", "5x7"], ["patches", "5x7"]),
        (["--preset", "soybean-1997", "--bdf-incidence", "95"], ["incidence", "95"]),
    ],
)
def test_cli_refuses_bad_input_in_one_line_and_writes_nothing(tmp_path, args, words):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("old")
    r = _cli(*args, "--out", str(out), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("phyllo export: "), r.stderr
    assert all(w in lines[0] for w in words), lines[0]
    assert "Traceback" not in r.stderr and r.stdout == ""
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_cli_refuses_an_output_path_that_is_a_file(tmp_path):
    f = tmp_path / "a-file"
    f.write_text("x")
    r = _cli("--preset", "soybean-1997", "--out", str(f), "--what", "spectra")
    assert r.returncode == 2 and "not a directory" in r.stderr
    assert f.read_text() == "x" and os.listdir(tmp_path) == ["a-file"]
