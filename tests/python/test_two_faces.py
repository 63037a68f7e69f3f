"""Both faces of a leaf: the dorsiventral model, measured files with a side column,
one leaf fitted to both faces (recovery of the model's own parameters), the
comparison with PROSPECT-D on measured leaves, and the refusals of bad input."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import phyllo
from phyllo.invert import invert, leaf_toml
from phyllo.invert._params import LeafMaker, contents
from phyllo.measured import (
    measured_faces,
    measured_spectrum,
    parse_measured_faces,
    read_measured_faces,
)

pytest.importorskip("scipy")

ROOT = Path(__file__).resolve().parents[2]
#: Leaves measured on both faces (JaLTER ERDP-2013-02, Noda et al. 2013), read from
#: the shared data beside the checkout, never copied into the package.
JALTER = ROOT.parent / "shared" / "data" / "jalter"
W = np.arange(400.0, 2501.0, 30.0)


def _phyllo():
    here = Path(sys.executable).parent / "phyllo"
    return str(here) if here.exists() else (shutil.which("phyllo") or "phyllo")


def _run(*args):
    """``phyllo ARGS``, its output captured."""
    return subprocess.run(
        [_phyllo(), *args], capture_output=True, text=True, check=False
    )


def _truth(**values):
    base = phyllo.Leaf.preset("soybean-0219-dorsiventral")
    return LeafMaker(base).make(values)


def _faces(leaf, w=W):
    s = phyllo.spectrum(leaf, side="both", wavelengths_nm=w, estimator="exact")
    return {
        side: {
            "wavelength_nm": w,
            "reflectance": s[side].reflectance,
            "transmittance": s[side].transmittance,
        }
        for side in ("adaxial", "abaxial")
    }


def test_the_dorsiventral_preset_darkens_the_abaxial_face_of_abmb():
    w = [450.0, 550.0, 670.0, 800.0]
    a = phyllo.spectrum(
        phyllo.Leaf.preset("soybean-0219"),
        side="both",
        wavelengths_nm=w,
        estimator="exact",
    )
    b = phyllo.spectrum(
        phyllo.Leaf.preset("soybean-0219-dorsiventral"),
        side="both",
        wavelengths_nm=w,
        estimator="exact",
    )
    # Spec 2.3: the abaxial face's visible reflectance falls from about 0.22 to
    # about 0.06; the near infrared barely moves.
    assert (a["abaxial"].reflectance[[0, 2]] > 0.18).all()
    assert (b["abaxial"].reflectance[[0, 2]] < 0.1).all()
    assert abs(a["abaxial"].reflectance[3] - b["abaxial"].reflectance[3]) < 0.02


def _both_faces_csv(path, step):
    """``phyllo spectrum --side both`` of the dorsiventral preset into ``path``."""
    p = _run(
        "spectrum",
        "--preset",
        "soybean-0219-dorsiventral",
        "--side",
        "both",
        "--estimator",
        "exact",
        "--wavelengths",
        f"400:2500:{step}",
        "--out",
        str(path),
    )
    assert p.returncode == 0, p.stderr
    return path


def test_a_spectrum_csv_with_both_faces_reads_as_two_faces(tmp_path):
    out = _both_faces_csv(tmp_path / "both.csv", 100)
    faces = read_measured_faces(out)
    assert faces.sides == ("adaxial", "abaxial")
    assert len(faces.wavelength_nm) == 22
    assert faces.face("abaxial").reflectance[0] != faces.face("adaxial").reflectance[0]


@pytest.mark.parametrize(
    "values",
    [
        {"palisade_pigment_fraction": 0.6, "palisade_water_fraction": 0.5},
        {
            "chlorophyll_ab_ug_cm2": 25.0,
            "palisade_pigment_fraction": 0.8,
            "palisade_water_fraction": 0.75,
            "water_cm": 0.012,
        },
    ],
)
def test_a_dorsiventral_leaf_comes_back_from_its_own_two_faces(values):
    truth = _truth(**values)
    fit = invert(_faces(truth), model="dorsiventral")
    assert fit.side == "both"
    want = contents(truth)
    for k in fit.free:
        assert fit.values[k] == pytest.approx(want[k], rel=0.10), k
    for side in ("adaxial", "abaxial"):
        assert fit.rms_sides[side]["reflectance"] < 1e-3
        assert fit.rms_sides[side]["transmittance"] < 1e-3


def test_one_face_alone_fits_and_predicts_the_other_from_the_same_leaf():
    truth = _truth(palisade_pigment_fraction=0.65, palisade_water_fraction=0.6)
    faces = _faces(truth)
    fit = invert(faces, model="dorsiventral", side="adaxial")
    assert fit.side == "adaxial" and set(fit.rms_sides) == {"adaxial"}
    both = invert(faces, model="dorsiventral", side="both")
    assert set(both.rms_sides) == {"adaxial", "abaxial"}
    doc = both.to_json()
    assert [r["side"] for r in doc["results"]] == ["adaxial", "abaxial"]
    assert set(doc["rms_sides"]) == {"adaxial", "abaxial"}
    rows = both.to_text("csv").splitlines()
    assert len(rows) == 1 + 2 * len(W)


def test_the_command_line_fits_the_file_phyllo_spectrum_writes(tmp_path):
    out = _both_faces_csv(tmp_path / "both.csv", 50)
    p = _run(
        "invert", "--model", "dorsiventral", "--measured", str(out), "--format", "json"
    )
    assert p.returncode == 0, p.stderr
    doc = json.loads(p.stdout)
    assert set(doc["rms_sides"]) == {"adaxial", "abaxial"}
    assert doc["rms_sides"]["abaxial"]["reflectance"] < 1e-3


@pytest.mark.parametrize(
    ("text", "side", "message"),
    [
        (
            (
                "side,wavelength_nm,reflectance\nadaxial,400,0.1\nadaxial,410,0.1\n"
                "abaxial,400,0.1\nabaxial,420,0.1\n"
            ),
            None,
            (
                "the abaxial face's wavelengths differ from the adaxial face's (first "
                "at 410 nm"
            ),
        ),
        (
            "side,wavelength_nm,reflectance\nupper,400,0.1\n",
            None,
            'invalid side: "upper" on line 2',
        ),
        (
            "side,wavelength_nm,reflectance\nadaxial,400,0.1\n",
            "abaxial",
            "invalid side: abaxial (measured m has adaxial",
        ),
        (
            "side,wavelength_nm,reflectance\nadaxial,400,0.1\n",
            "both",
            "invalid side: both (measured m has only the adaxial face",
        ),
    ],
)
def test_bad_two_face_files_are_refused_in_one_line(text, side, message):
    with pytest.raises(ValueError, match=None) as e:
        parse_measured_faces(text, "m").only(side)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_bad_input_from_the_command_line_exits_2_and_writes_nothing(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("side,wavelength_nm,reflectance\nadaxial,400,0.1\nabaxial,405,0.1\n")
    out = tmp_path / "fit.json"
    p = _run(
        "invert", "--model", "dorsiventral", "--measured", str(bad), "--out", str(out)
    )
    assert p.returncode == 2
    assert "wavelengths differ" in p.stderr and len(p.stderr.splitlines()) == 1
    assert not out.exists()
    leaf = tmp_path / "dv.toml"
    leaf.write_text(
        leaf_toml(phyllo.Leaf.preset("soybean-0219-dorsiventral")).replace(
            "palisade_pigment_fraction = 0.7", "palisade_pigment_fraction = 1.5"
        )
    )
    p = _run(
        "spectrum",
        "--leaf",
        str(leaf),
        "--estimator",
        "exact",
        "--out",
        str(tmp_path / "s.csv"),
    )
    assert p.returncode == 2
    assert "palisade_pigment_fraction: 1.5" in p.stderr, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "s.csv").exists()
    with pytest.raises(ValueError, match="palisade_water_fraction"):
        phyllo.Leaf.preset("soybean-0219-dorsiventral").replace(
            palisade_water_fraction=-0.1
        )


def test_faces_of_one_side_twice_are_refused():
    m = measured_spectrum([400.0, 410.0], [0.1, 0.1])
    with pytest.raises(ValueError, match="adaxial given twice"):
        measured_faces([m, m])


@pytest.mark.skipif(
    not JALTER.is_dir(), reason="shared/data/jalter not beside the checkout"
)
def test_compare_runs_a_measured_leaf_against_prospect_d(tmp_path):
    pytest.importorskip("prosail")
    out = tmp_path / "compare.json"
    p = _run(
        "compare",
        "--measured",
        str(JALTER),
        "--limit",
        "1",
        "--model",
        "dorsiventral",
        "--out",
        str(out),
    )
    assert p.returncode == 0, p.stderr
    assert "| dorsiventral |" in p.stdout and "| prospect-d |" in p.stdout
    doc = json.loads(out.read_text())
    s = doc["summary"]
    for model in ("dorsiventral", "prospect-d"):
        for what in ("fit", "predicted"):
            for side in ("adaxial", "abaxial"):
                v = s[model][what][side]["reflectance"]
                assert 0 < v < 0.2, (model, what, side, v)
    # A two-face fit reproduces both faces about as well as each face's own fit.
    dv = s["dorsiventral"]
    assert (
        dv["both"]["abaxial"]["reflectance"] < 2 * dv["fit"]["abaxial"]["reflectance"]
    )


def test_the_servers_fit_takes_a_two_face_file_whole_or_one_face():
    """``POST /api/invert`` (its request handler, as the explorer's fit panel sends
    it): a CSV with a side column is one leaf's faces, fitted together by default."""
    from phyllo.serve._invert import invert_request

    truth = _truth(palisade_pigment_fraction=0.5)
    text = phyllo.spectrum(
        truth, side="both", wavelengths_nm=W, estimator="exact"
    ).to_csv()
    body = {"preset": "soybean-0219-dorsiventral", "csv": text, "filename": "dv.csv"}
    both = invert_request(body)
    assert [r["side"] for r in both["results"]] == ["adaxial", "abaxial"]
    assert set(both["rms_sides"]) == {"adaxial", "abaxial"}
    assert both["values"]["palisade_pigment_fraction"] == pytest.approx(0.5, rel=0.02)
    one = invert_request({**body, "side": "abaxial"})
    assert [r["side"] for r in one["results"]] == ["abaxial"]
    assert set(one["rms_sides"]) == {"abaxial"}


def test_compare_fits_a_one_face_leaf_on_that_face_only(tmp_path):
    """A leaf measured on one face (LOPEX93's layout, no side column): its per-face
    fit, and ``-`` / null where a two-face leaf would have more."""
    from phyllo.compare import compare, markdown, summary

    s = phyllo.spectrum(_truth(), side="adaxial", wavelengths_nm=W, estimator="exact")
    a = s["adaxial"]
    rows = "\n".join(
        f"{w:g},{float(r)!r},{float(t)!r}"
        for w, r, t in zip(W, a.reflectance, a.transmittance)
    )
    (tmp_path / "one.csv").write_text(
        "wavelength_nm,reflectance,transmittance\n" + rows + "\n"
    )
    results = compare(tmp_path, ["dorsiventral"], prospect=False)
    v = summary(results)["dorsiventral"]
    assert v["fit"]["adaxial"]["reflectance"] < 1e-3
    assert v["fit"]["abaxial"]["reflectance"] is None
    assert v["both"]["adaxial"]["reflectance"] is None
    assert v["predicted"]["abaxial"]["transmittance"] is None
    assert v["seconds"]["both"] is None and v["seconds"]["adaxial"] > 0
    line = markdown(results).splitlines()[2]
    assert line.startswith("| dorsiventral | 0.0") and "| - / - |" in line
    json.dumps(summary(results), allow_nan=False)


def test_the_servers_fit_reads_a_percent_file_with_its_own_column_names():
    """``POST /api/invert``'s ``csv`` with ``columns`` and ``percent``, as the
    reader takes them; a percent file without ``percent`` is refused in the API's
    words."""
    from phyllo.serve._invert import invert_request

    s = phyllo.spectrum(_truth(), side="adaxial", wavelengths_nm=W, estimator="exact")[
        "adaxial"
    ]
    rows = "".join(
        f"{w:g};{100 * float(r)!r};{100 * float(t)!r}\n"
        for w, r, t in zip(W, s.reflectance, s.transmittance)
    )
    text = "Lambda;Refl;Trans\n" + rows
    body = {"preset": "soybean-0219-dorsiventral", "csv": text, "filename": "p.csv"}
    with pytest.raises(ValueError) as e:
        invert_request({**body, "columns": {"wl": "Lambda"}})
    assert "looks like percent" in str(e.value) and '"percent": true' in str(e.value)
    fit = invert_request({**body, "columns": {"wl": "Lambda"}, "percent": True})
    assert fit["rms"]["reflectance"] < 1e-3
    with pytest.raises(TypeError, match='invalid percent: "yes"'):
        invert_request({**body, "percent": "yes"})
    with pytest.raises(
        ValueError, match='invalid percent: true .allowed: only with "csv"'
    ):
        invert_request(
            {"measured": "soybean", "preset": "soybean-0219", "percent": True}
        )
