"""phyllo.invert: recovery of synthetic leaves, the uncertainties against the spread
of repeated fits, the fitted leaf file through ``phyllo spectrum``, the derived
per-area contents, and the refusals of bad input (Python and command line)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import phyllo
from phyllo.invert import DEFAULT_FREE, invert
from phyllo.invert._params import LeafMaker, contents, derived
from phyllo.measured import lopex, measured_spectrum, parse_measured

pytest.importorskip("scipy")

#: Monte Carlo noise of 10^5 rays: the standard error of a fraction p.
RAYS = 100_000

#: A coarse grid over 400-2500 nm: every band's absorbers, few solves.
W = np.arange(400.0, 2501.0, 30.0)


def _noisy(leaf, w, rng, side="adaxial", grid=None, rays=RAYS):
    """The exact spectrum of ``leaf`` with the Gaussian noise of ``rays`` Monte
    Carlo rays (sd sqrt(p(1-p)/rays), the analog estimator's), and its weights."""
    s = phyllo.spectrum(
        leaf, side=side, wavelengths_nm=w, estimator="exact", grid=grid
    )[side]
    r, t = s.reflectance, s.transmittance
    sr = np.sqrt(r * (1 - r) / rays)
    st = np.sqrt(t * (1 - t) / rays)
    return r + rng.normal(0, sr), t + rng.normal(0, st)


def _truth(model, chl, car, water, dry):
    start = phyllo.Leaf.preset({"abmb": "soybean-0219", "abmu": "corn-0141"}[model])
    return LeafMaker(start).make(
        {
            "chlorophyll_ab_ug_cm2": chl,
            "carotenoids_ug_cm2": car,
            "water_cm": water,
            "dry_matter_g_cm2": dry,
        }
    )


def test_derived_contents_are_concentrations_times_mesophyll_thickness():
    leaf = phyllo.Leaf.preset("soybean-0219")
    d = leaf.to_dict()
    t_m = d["thickness_m"] * 100 * d["mesophyll_fraction"]
    got = derived(leaf)
    chl = (d["chlorophyll_a_g_cm3"] + d["chlorophyll_b_g_cm3"]) * t_m * 1e6
    assert got["chlorophyll_ab_ug_cm2"] == pytest.approx(chl, rel=1e-12)
    assert got["carotenoids_ug_cm2"] == pytest.approx(
        d["carotenoids_g_cm3"] * t_m * 1e6
    )
    assert got["water_cm"] == pytest.approx(t_m)
    dry = (d["protein_g_cm3"] + d["cellulose_g_cm3"] + d["lignin_g_cm3"]) * t_m
    assert got["dry_matter_g_cm2"] == pytest.approx(dry)
    old = phyllo.Leaf.preset("soybean-1997")
    assert derived(old)["chlorophyll_ab_ug_cm2"] == 43.62
    assert derived(old)["water_cm"] is None


def test_the_leaf_maker_keeps_contents_per_area_and_the_chlorophyll_ratio():
    start = phyllo.Leaf.preset("soybean-0219")
    c0 = contents(start)
    leaf = LeafMaker(start).make({"water_cm": 2 * c0["water_cm"]})
    c = contents(leaf)
    for k in ("chlorophyll_ab_ug_cm2", "carotenoids_ug_cm2", "dry_matter_g_cm2"):
        assert c[k] == pytest.approx(c0[k], rel=1e-12)
    d0, d = start.to_dict(), leaf.to_dict()
    ratio0 = d0["chlorophyll_a_g_cm3"] / d0["chlorophyll_b_g_cm3"]
    assert d["chlorophyll_a_g_cm3"] / d["chlorophyll_b_g_cm3"] == pytest.approx(ratio0)
    assert d["mesophyll_fraction"] == d0["mesophyll_fraction"]
    # Only the optical depths and t_m reach the spectrum: the same contents over
    # another mesophyll fraction give the same spectrum.
    other = LeafMaker(start.replace(mesophyll_fraction=0.8)).make(
        {k: c0[k] for k in ("chlorophyll_ab_ug_cm2", "carotenoids_ug_cm2", "water_cm")}
        | {"dry_matter_g_cm2": c0["dry_matter_g_cm2"]}
    )
    a = phyllo.spectrum(start, wavelengths_nm=[550.0, 1450.0], estimator="exact")
    b = phyllo.spectrum(other, wavelengths_nm=[550.0, 1450.0], estimator="exact")
    np.testing.assert_allclose(
        a["adaxial"].reflectance, b["adaxial"].reflectance, rtol=1e-9
    )


@pytest.mark.parametrize(
    ("chl", "car", "water", "dry"),
    [(15.0, 4.0, 0.006, 0.003), (45.0, 10.0, 0.012, 0.006), (80.0, 18.0, 0.025, 0.010)],
)
def test_recovery_of_synthetic_abmb_leaves_within_lopex_ranges(chl, car, water, dry):
    """Chlorophyll within 10% and water within 5% of the truth, from R and T with
    the noise of 10^5 rays, and the truth within 4 reported standard deviations."""
    rng = np.random.default_rng(int(chl))
    truth = _truth("abmb", chl, car, water, dry)
    r, t = _noisy(truth, W, rng)
    fit = invert(
        {"wavelength_nm": W, "reflectance": r, "transmittance": t}, model="abmb"
    )
    got = fit.derived
    assert abs(got["chlorophyll_ab_ug_cm2"] / chl - 1) < 0.10
    assert abs(got["water_cm"] / water - 1) < 0.05
    for k, v in zip(DEFAULT_FREE["abmb"], (chl, car, water, dry)):
        assert abs(fit.values[k] - v) < 4 * fit.uncertainty[k], k
    assert fit.rms["reflectance"] < 3 * np.sqrt(0.25 / RAYS)


def test_recovery_of_a_synthetic_abmu_leaf():
    rng = np.random.default_rng(7)
    truth = _truth("abmu", 55.0, 9.0, 0.016, 0.004)
    w = np.arange(400.0, 2501.0, 60.0)
    r, t = _noisy(truth, w, rng, grid=8)
    fit = invert(
        {"wavelength_nm": w, "reflectance": r, "transmittance": t},
        model="abmu",
        grid=8,
    )
    assert abs(fit.derived["chlorophyll_ab_ug_cm2"] / 55.0 - 1) < 0.10
    assert abs(fit.derived["water_cm"] / 0.016 - 1) < 0.05


def test_recovery_from_reflectance_alone_and_the_abaxial_side():
    rng = np.random.default_rng(3)
    truth = _truth("abmb", 35.0, 7.0, 0.010, 0.005)
    r, _ = _noisy(truth, W, rng, side="abaxial")
    fit = invert({"wavelength_nm": W, "reflectance": r}, model="abmb", side="abaxial")
    assert fit.measured.transmittance is None and fit.rms["transmittance"] is None
    assert abs(fit.derived["chlorophyll_ab_ug_cm2"] / 35.0 - 1) < 0.10
    assert abs(fit.derived["water_cm"] / 0.010 - 1) < 0.05


def test_arrays_as_a_tuple_are_one_spectrum_and_a_tuple_of_inputs_many():
    """``(wavelength_nm, reflectance[, transmittance])`` is one spectrum, fitted as
    the same arrays in a mapping are; a tuple of inputs is several."""
    rng = np.random.default_rng(3)
    truth = _truth("abmb", 35.0, 7.0, 0.010, 0.005)
    r, t = _noisy(truth, W, rng)
    as_map = invert({"wavelength_nm": W, "reflectance": r}, model="abmb")
    as_tuple = invert((W, r), model="abmb")
    assert as_tuple.values == as_map.values
    both = invert((W, r, t), model="abmb")
    assert both.measured.transmittance is not None
    many = invert(((W, r), {"wavelength_nm": W, "reflectance": r}), model="abmb")
    assert [f.values for f in many] == [as_map.values, as_map.values]


def test_abm97_chlorophyll_comes_back_from_visible_reflectance_and_transmittance():
    rng = np.random.default_rng(11)
    truth = phyllo.Leaf.preset("soybean-1997").replace(chlorophyll_ug_cm2=30.0)
    w = np.arange(400.0, 701.0, 10.0)
    r, t = _noisy(truth, w, rng)
    fit = invert(
        {"wavelength_nm": w, "reflectance": r, "transmittance": t}, model="abm97"
    )
    assert fit.free == DEFAULT_FREE["abm97"]
    assert abs(fit.derived["chlorophyll_ab_ug_cm2"] / 30.0 - 1) < 0.05


def test_reported_standard_deviations_match_the_spread_of_repeated_fits():
    """40 noisy copies of one leaf (noise of 10^5 rays, weights 1/variance), fitted
    in one parallel batch: the standard deviation of the fitted values agrees with
    the mean reported one within a factor of 1.5 for every free parameter."""
    rng = np.random.default_rng(2024)
    truth = _truth("abmb", 40.0, 8.0, 0.010, 0.005)
    w = np.arange(400.0, 2501.0, 50.0)
    s = phyllo.spectrum(truth, wavelengths_nm=w, estimator="exact")["adaxial"]
    var = s.reflectance * (1 - s.reflectance) / RAYS
    copies = []
    for _ in range(40):
        r, t = _noisy(truth, w, rng)
        # One weight per wavelength for R and T: the mean of their inverse variances.
        copies.append(
            {
                "wavelength_nm": w,
                "reflectance": r,
                "transmittance": t,
                "weight": 1 / var,
            }
        )
    fits = invert(copies, model="abmb")
    assert len(fits) == 40
    for k in DEFAULT_FREE["abmb"]:
        spread = np.std([f.values[k] for f in fits], ddof=1)
        reported = np.mean([f.uncertainty[k] for f in fits])
        assert 1 / 1.5 < spread / reported < 1.5, (k, spread, reported)


def test_correlations_are_symmetric_with_unit_diagonal():
    m = lopex("soybean").select(W)
    fit = invert(m, model="abmb")
    c = fit.correlation
    np.testing.assert_allclose(c, c.T, atol=1e-12)
    np.testing.assert_allclose(np.diag(c), 1.0, atol=1e-9)
    assert (np.abs(c) <= 1 + 1e-9).all()
    assert fit.evaluations > 0 and fit.seconds > 0


def test_a_gaussian_prior_pulls_toward_its_mean():
    m = lopex("soybean").select(W)
    free = invert(m, model="abmb")
    pulled = invert(m, model="abmb", prior={"carotenoids_ug_cm2": (12.0, 0.01)})
    assert abs(pulled.values["carotenoids_ug_cm2"] - 12.0) < 0.1
    assert abs(free.values["carotenoids_ug_cm2"] - 12.0) > 1.0
    assert pulled.uncertainty["carotenoids_ug_cm2"] <= 0.01 * (1 + 1e-6)


def _cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "phyllo.invert", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        check=False,
    )


def _exact_spectrum(exe, leaf, wavelength_nm):
    """``phyllo spectrum --estimator exact`` of the leaf file at those wavelengths:
    its one result row."""
    w = ",".join(f"{x:g}" for x in wavelength_nm)
    p = subprocess.run(
        [str(exe), "spectrum", "--leaf", str(leaf), "--estimator", "exact"]
        + ["--wavelengths", w, "--format", "json"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert p.returncode == 0, p.stderr
    (row,) = json.loads(p.stdout)["results"]
    return row


def test_the_fitted_leaf_file_reproduces_the_fit_through_phyllo_spectrum(tmp_path):
    out, leaf, png = tmp_path / "fit.json", tmp_path / "fit.toml", tmp_path / "fit.png"
    p = _cli(
        "--model",
        "abmb",
        "--measured",
        "lopex:walnut",
        "--wavelengths",
        "400:2500:100",
        "--out",
        str(out),
        "--out-leaf",
        str(leaf),
        "--plot",
        str(png),
    )
    assert p.returncode == 0, p.stderr
    fit = json.loads(out.read_text())
    assert set(fit) >= {
        "leaf",
        "free",
        "uncertainty",
        "correlation",
        "derived",
        "rms",
        "results",
        "evaluations",
        "seconds",
    }
    assert set(fit["derived"]) == {
        "chlorophyll_ab_ug_cm2",
        "carotenoids_ug_cm2",
        "water_cm",
        "dry_matter_g_cm2",
    }
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = phyllo.Leaf.from_file(leaf)
    assert again.to_dict() == fit["leaf"]
    exe = Path(sys.executable).with_name("phyllo")
    if not exe.exists():
        pytest.skip("the phyllo binary is not installed beside this interpreter")
    res = fit["results"][0]
    row = _exact_spectrum(exe, leaf, res["wavelength_nm"])
    # The fit solves from the solver's table in optical depth (within 3e-8).
    np.testing.assert_allclose(
        row["reflectance"], res["reflectance"], rtol=0, atol=1e-7
    )
    np.testing.assert_allclose(
        row["transmittance"], res["transmittance"], rtol=0, atol=1e-7
    )
    # Solving every leaf afresh, the fitted spectrum is phyllo spectrum's, bit for bit.
    p = _cli(
        "--model",
        "abmb",
        "--measured",
        "lopex:walnut",
        "--wavelengths",
        "400:2500:300",
        "--no-table",
        "--out",
        str(out),
        "--out-leaf",
        str(leaf),
    )
    assert p.returncode == 0, p.stderr
    res = json.loads(out.read_text())["results"][0]
    row = _exact_spectrum(exe, leaf, res["wavelength_nm"])
    assert row["reflectance"] == res["reflectance"]
    assert row["transmittance"] == res["transmittance"]


def test_csv_leaves_unmeasured_columns_empty_and_batches_give_a_row_each(tmp_path):
    f = tmp_path / "r.csv"
    m = lopex("soybean").select(W)
    rows = "\n".join(f"{w:g},{r}" for w, r in zip(m.wavelength_nm, m.reflectance))
    f.write_text("# reflectance only\nwavelength_nm,reflectance\n" + rows + "\n")
    p = _cli("--model", "abmb", "--measured", str(f), "--format", "csv")
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0].split(",")[4:] == ["measured_transmittance", "transmittance"]
    assert lines[1].endswith(",,")
    p = _cli("--model", "abmb", "--measured", str(f), str(f), "--format", "csv")
    assert p.returncode == 0, p.stderr
    assert len(p.stdout.splitlines()) == 3
    p = _cli(
        "--model",
        "abmb",
        "--measured",
        str(tmp_path),
        "lopex:soybean",
        "--wavelengths",
        "400:2500:300",
    )
    assert p.returncode == 0, p.stderr
    # Several fits: one JSON document, an array.
    assert [f["name"] for f in json.loads(p.stdout)] == ["r", "lopex:soybean"]


def test_measured_csv_reader_takes_lopex_files_and_a_weight_column():
    m = lopex("0141-0142")
    assert len(m.wavelength_nm) == 2101 and m.wavelength_nm[0] == 400.0
    assert "0141" in m.provenance
    m = parse_measured("wavelength_nm,transmittance,weight\n500,0.1,2\n600,0.2,0\n")
    assert m.reflectance is None
    np.testing.assert_array_equal(m.weight, [2.0, 0.0])
    assert m.select([600.0]).transmittance.tolist() == [0.2]


BAD_PYTHON = [
    ({"measured": {"wavelength_nm": [500.0]}}, "no reflectance or transmittance"),
    ({"measured": {"reflectance": [0.1]}}, "no wavelength_nm"),
    (
        {"measured": {"wavelength_nm": [300.0, 500.0], "reflectance": [0.1, 0.1]}},
        "invalid wavelengths_nm: 300",
    ),
    (
        {"measured": {"wavelength_nm": [500.0], "reflectance": [1.5]}},
        "invalid reflectance: 1.5",
    ),
    (
        {"measured": {"wavelength_nm": [500.0], "reflectance": [np.nan]}},
        "invalid reflectance: nan",
    ),
    (
        {
            "measured": {
                "wavelength_nm": [500.0],
                "reflectance": [0.6],
                "transmittance": [0.5],
            }
        },
        "invalid reflectance + transmittance: 1.1",
    ),
    ({"free": ["bogus"]}, "invalid free: unknown key 'bogus'"),
    ({"free": ["water_cm"], "fixed": {"water_cm": 0.01}}, "is also fixed"),
    ({"fixed": {"bogus": 1.0}}, "invalid fixed: unknown key 'bogus'"),
    ({"bounds": {"water_cm": (0.02, 0.05)}}, "excludes the start"),
    ({"free": ["dry_matter_g_cm2", "protein_g_cm2"]}, "dry matter or its parts"),
    ({"model": "abmu", "start": "soybean-0219"}, "invalid model"),
]


@pytest.mark.parametrize(("kw", "message"), BAD_PYTHON)
def test_bad_input_raises_one_line_value_error(kw, message):
    kw = {
        "measured": {"wavelength_nm": [500.0, 900.0], "reflectance": [0.1, 0.4]},
        "model": "abmb",
    } | kw
    with pytest.raises(ValueError) as e:
        invert(kw.pop("measured"), **kw)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_bad_input_from_the_command_line_exits_2_and_writes_nothing(tmp_path):
    no_w = tmp_path / "no_w.csv"
    no_w.write_text("band,reflectance\n500,0.1\n")
    no_rt = tmp_path / "no_rt.csv"
    no_rt.write_text("wavelength_nm,absorptance\n500,0.1\n")
    over = tmp_path / "over.csv"
    over.write_text("wavelength_nm,reflectance,transmittance\n500,0.7,0.4\n")
    out = tmp_path / "out.json"
    cases = [
        (["--measured", str(no_w)], "no wavelength_nm column"),
        (["--measured", str(no_rt)], "no reflectance or transmittance column"),
        (["--measured", str(over)], "invalid reflectance + transmittance"),
        (
            ["--measured", "lopex:soybean", "--wavelengths", "350:500:50"],
            "invalid --wavelengths: 350",
        ),
        (
            ["--measured", "lopex:soybean", "--free", "water_cm,nope"],
            "invalid --free: unknown key 'nope'",
        ),
        (
            [
                "--measured",
                "lopex:soybean",
                "--free",
                "water_cm",
                "--fix",
                "water_cm=0.01",
            ],
            "invalid --free: 'water_cm' is also fixed",
        ),
        (
            ["--measured", "lopex:soybean", "--bounds", "water_cm=0.05:0.08"],
            "invalid --bounds: water_cm",
        ),
        (["--measured", "lopex:nothing"], "unknown measured spectrum"),
    ]
    for args, message in cases:
        p = _cli("--model", "abmb", "--out", str(out), *args)
        assert p.returncode == 2, (args, p.stderr)
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], (args, p.stderr)
        assert not out.exists()


def test_measured_spectrum_refuses_decreasing_wavelengths():
    with pytest.raises(ValueError, match="increasing"):
        measured_spectrum([600.0, 500.0], [0.1, 0.1])


def test_a_parameter_the_spectrum_ignores_gets_no_standard_deviation():
    """In abm97-reduced the oblateness only perturbs rays reflected off the top,
    which leave the leaf whatever their direction: R and T do not depend on it."""
    m = lopex("soybean").select(np.arange(400.0, 701.0, 25.0))
    fit = invert(m, model="abm97-reduced", free=["chlorophyll_ug_cm2", "ob"])
    assert np.isnan(fit.uncertainty["ob"])
    assert np.isfinite(fit.uncertainty["chlorophyll_ug_cm2"])
    assert json.loads(fit.to_text("json"))["uncertainty"]["ob"] is None


def test_named_free_sets_expand_to_the_defaults_and_the_lobes():
    from phyllo.invert import STRUCTURE_FREE
    from phyllo.invert._params import check_free

    assert check_free("abmb", "default", {}) == DEFAULT_FREE["abmb"]
    lobes = ("cuticle_undulations", "epidermis_cell_caps", "spongy_cell_caps")
    assert check_free("abmu", "structure", {}) == DEFAULT_FREE["abmu"] + lobes
    assert STRUCTURE_FREE["abmb"][-2] == "palisade_cell_caps"
    assert "water_cm" not in check_free("abmb", "structure", {"water_cm": 0.01})
