"""The measured-spectrum reader's forgiving side: header names in any case, with
quotes, aliases and a column mapping; comma, semicolon, tab and whitespace
delimiters; percent refused or divided; and the one-line refusals of a duplicated
or missing column, from Python and from ``phyllo invert``/``phyllo compare``."""

import json
import subprocess
import sys

import numpy as np
import pytest

import phyllo
from phyllo import _measured_table as measured_table
from phyllo.invert import invert
from phyllo.measured import (
    lopex,
    parse_measured,
    parse_measured_faces,
    read_measured,
    read_measured_faces,
)

W = [500.0, 600.0]
R = [0.1, 0.2]
T = [0.3, 0.4]


def _refused(text, message, **kw):
    """``parse_measured_faces`` refuses ``text`` in one line holding ``message``."""
    with pytest.raises(ValueError) as e:
        parse_measured_faces(text, "m.csv", **kw)
    assert message in str(e.value), str(e.value)
    assert "\n" not in str(e.value)
    return str(e.value)


def _cli(*args, module="phyllo.invert"):
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        capture_output=True,
        text=True,
        check=False,
    )


@pytest.mark.parametrize(
    "name",
    [
        "wavelength_nm",
        "Wavelength_nm",
        "wavelength",
        "WAVELENGTH",
        "wl",
        "WL",
        "lambda",
        "Lambda",
        "nm",
        "NM",
        "wavelength (nm)",
        "Wavelength (nm)",
        "wavelength  (nm)",
    ],
)
def test_every_wavelength_alias_in_any_case(name):
    m = parse_measured(f"{name},reflectance\n500,0.1\n600,0.2\n")
    assert m.wavelength_nm.tolist() == W and m.reflectance.tolist() == R


@pytest.mark.parametrize(
    ("r", "t"),
    [
        ("reflectance", "transmittance"),
        ("r", "t"),
        ("R", "T"),
        ("refl", "trans"),
        ("Refl", "Trans"),
        ("REFLECTANCE", "Transmittance"),
    ],
)
def test_every_reflectance_and_transmittance_alias(r, t):
    m = parse_measured(f"wl,{r},{t}\n500,0.1,0.3\n600,0.2,0.4\n")
    assert m.reflectance.tolist() == R and m.transmittance.tolist() == T


def test_weight_and_side_in_any_case_and_other_columns_ignored():
    text = (
        "SIDE,Wavelength,R,reflectance_se,T,absorptance,Weight,notes\n"
        "Adaxial,500,0.1,0.01,0.3,0.6,1,a\n"
        "adaxial,600,0.2,0.01,0.4,0.4,2,b\n"
        "ABAXIAL,500,0.1,0.01,0.3,0.6,1,c\n"
        "abaxial,600,0.2,0.01,0.4,0.4,0,d\n"
    )
    faces = parse_measured_faces(text, "m")
    assert faces.sides == ("adaxial", "abaxial")
    assert faces.face("abaxial").weight.tolist() == [1.0, 0.0]
    assert faces.face("adaxial").transmittance.tolist() == T


@pytest.mark.parametrize(
    ("text", "delimiter"),
    [
        ("wl,R,T\n500,0.1,0.3\n600,0.2,0.4\n", "comma"),
        ("wl, R, T\n500, 0.1, 0.3\n600 ,0.2 , 0.4\n", "comma and spaces"),
        ("wl;R;T\n500;0.1;0.3\n600;0.2;0.4\n", "semicolon"),
        ("wl\tR\tT\n500\t0.1\t0.3\n600\t0.2\t0.4\n", "tab"),
        ("wl R T\n500 0.1 0.3\n600 0.2 0.4\n", "space"),
        ("  wl    R   T\n500   0.1  0.3\n 600\t0.2     0.4  \n", "whitespace runs"),
        ("wl,R,T,\n500,0.1,0.3,\n600,0.2,0.4,\n", "trailing comma"),
        ("wl\tR\tT\t\n500\t0.1\t0.3\t\n600\t0.2\t0.4\t\n", "trailing tab"),
        ("wl,R,T\r\n500,0.1,0.3\r\n600,0.2,0.4\r\n", "CRLF"),
        ("\ufeffwl;R;T\n500;0.1;0.3\n600;0.2;0.4\n", "byte-order mark"),
    ],
)
def test_each_delimiter_is_detected_from_the_header(text, delimiter):
    m = parse_measured(text)
    assert m.wavelength_nm.tolist() == W, delimiter
    assert m.reflectance.tolist() == R and m.transmittance.tolist() == T


def test_quoted_names_and_cells():
    for text in (
        (
            '"wavelength_nm","reflectance","transmittance"\n"500","0.1","0.3"\n'
            '"600","0.2","0.4"\n'
        ),
        "'Wavelength (nm)';'R';'T'\n500;0.1;0.3\n600;0.2;0.4\n",
        ' "Wavelength, nm" , "R" , "T"\n500,0.1,0.3\n600,0.2,0.4\n',
        '"wavelength (nm)"   "R"  "T"\n500 0.1 0.3\n600 0.2 0.4\n',
    ):
        if "Wavelength, nm" in text:
            m = parse_measured(text, columns={"wl": "Wavelength, nm"})
        else:
            m = parse_measured(text)
        assert m.wavelength_nm.tolist() == W and m.transmittance.tolist() == T


def test_a_commented_header_and_the_provenance_line():
    m = parse_measured("# from the lab\n# wl\tR\n500\t0.1\n600\t0.2\n")
    assert m.provenance == "from the lab" and m.reflectance.tolist() == R
    m = lopex("lettuce")
    assert len(m.wavelength_nm) == 2101 and m.transmittance is not None


def test_a_tab_separated_row_with_an_empty_last_cell_is_its_own_column():
    _refused("wl\tR\tT\n500\t0.1\t\n", "invalid transmittance: nan at 500 nm (allowed")


@pytest.mark.parametrize(
    ("header", "names"),
    [
        ("wl,wavelength,R", ('"wl"', '"wavelength"', "wavelength_nm")),
        ("wavelength_nm,R,refl", ('"R"', '"refl"', "reflectance")),
        ("wavelength_nm,T,Transmittance", ('"T"', '"Transmittance"', "transmittance")),
        ("side,wl,R,Side", ('"side"', '"Side"', "side")),
    ],
)
def test_a_duplicated_column_is_refused_naming_both(header, names):
    cells = ",".join(["500" if "w" in h.lower() else "0.1" for h in header.split(",")])
    message = _refused(f"{header}\n{cells}\n", "invalid measured file m.csv: columns")
    first, second, key = names
    assert f"columns {first} and {second} both mean {key}" in message


def test_a_mapping_names_the_files_own_columns():
    text = "Lambda;Refl;Tr;SE\n500;0.1;0.3;0\n600;0.2;0.4;0\n"
    for columns in (
        {"wavelength_nm": "Lambda", "reflectance": "Refl", "transmittance": "Tr"},
        {"wl": "Lambda", "R": "Refl", "T": "Tr"},
        {"WL": "lambda", "r": " refl ", "t": "TR"},
        "wl=Lambda,R=Refl,T=Tr",
    ):
        m = parse_measured(text, columns=columns)
        assert m.wavelength_nm.tolist() == W and m.reflectance.tolist() == R
        assert m.transmittance.tolist() == T
    # Unmapped quantities are still found by their aliases.
    m = parse_measured("Lambda,R\n500,0.1\n600,0.2\n", columns={"wl": "Lambda"})
    assert m.reflectance.tolist() == R
    # A mapping claims its column: R and T swapped, no duplicate.
    m = parse_measured("wl,R,T\n500,0.3,0.1\n600,0.4,0.2\n", columns="R=T,T=R")
    assert m.reflectance.tolist() == R and m.transmittance.tolist() == T
    # A mapping settles a duplicated column: the other one is ignored.
    m = parse_measured("wl,wavelength,R\n500,1,0.1\n600,2,0.2\n", columns={"wl": "wl"})
    assert m.wavelength_nm.tolist() == W


def test_a_mapped_column_missing_from_the_file_is_refused_listing_its_columns():
    message = _refused(
        "Lambda;Refl\n500;0.1\n",
        'invalid columns: reflectance="Reflect" is not a column of m.csv',
        columns={"wl": "Lambda", "R": "Reflect"},
    )
    assert 'columns: "Lambda", "Refl"; allowed: one of them' in message


@pytest.mark.parametrize(
    ("columns", "message"),
    [
        ({"lam": "x"}, "invalid columns: unknown key 'lam' (allowed: wavelength_nm or"),
        ({"R": ""}, "invalid columns: R='' (allowed: a header name"),
        ({"R": 3}, "invalid columns: R=3 (allowed: a header name"),
        ({"wl": "a", "wavelength_nm": "b"}, "wl and wavelength_nm both map"),
        ({"R": "x", "T": "X"}, 'reflectance and transmittance both name "X"'),
        ("wl:Lambda", "invalid columns: 'wl:Lambda' (allowed: KEY=COLUMN,..."),
        (["wl"], "invalid columns: list (allowed: a mapping"),
    ],
)
def test_a_bad_mapping_is_refused_in_one_line(columns, message):
    _refused("wl,R\n500,0.1\n", message, columns=columns)


def test_percent_is_refused_or_divided():
    text = "wl,R,T\n500,0.1,0.3\n600,0.2,0.4\n700,41.5,30\n"
    message = _refused(text, "invalid reflectance: 41.5 on line 4 of m.csv")
    assert message == (
        "invalid reflectance: 41.5 on line 4 of m.csv looks like percent (allowed: "
        "fractions 0-1; pass percent=True or divide by 100)"
    )
    _refused(
        "wl,R,T\n500,0.1,30\n600,41.5,0.4\n",
        "invalid transmittance: 30 on line 2 of m.csv looks like percent",
    )
    m = parse_measured("wl,R,T\n500,10,30\n600,20,40\n", percent=True)
    np.testing.assert_allclose(m.reflectance, R)
    np.testing.assert_allclose(m.transmittance, T)
    # Then the usual range check: above 100% is refused.
    _refused(
        "wl,R\n500,120\n",
        "invalid reflectance: 1.2 at 500 nm (allowed: a fraction in [0, 1])",
        percent=True,
    )
    # Between 1 and the percent threshold: the usual range check.
    _refused("wl,R\n500,1.2\n", "invalid reflectance: 1.2 at 500 nm")
    _refused("wl,R\n500,0.1\n", "invalid percent: 'yes'", percent="yes")


def test_other_refusals_say_how_the_header_was_read():
    message = _refused(
        "band\treflectance\n500\t0.1\n", "no wavelength_nm column in the header"
    )
    assert 'read as 2 tab-separated columns: "band", "reflectance"' in message
    _refused("400,0.1\n500,0.2\n", 'line 1 "400,0.1" is numbers, not a header')
    _refused(
        "wl\tR\n500,0.1\n", "line 2 has 1 cells (allowed: 2, as the header, tab-sep"
    )
    _refused("wl;R\n500;0,1\n", 'invalid reflectance: "0,1" on line 2 of m.csv')
    _refused("wl,absorptance\n500,0.1\n", "no reflectance or transmittance column")


def test_files_read_with_a_mapping_and_percent(tmp_path):
    f = tmp_path / "leaf.txt"
    f.write_text("Lambda\tRefl\tTrans\n500\t10\t30\n600\t20\t40\n")
    kw = {"columns": {"wl": "Lambda", "R": "Refl", "T": "Trans"}, "percent": True}
    m = read_measured(f, **kw)
    assert m.name == "leaf"
    np.testing.assert_allclose(m.transmittance, T)
    faces = read_measured_faces(f, side="abaxial", **kw)
    assert faces.sides == ("abaxial",)


def test_a_file_is_split_once_per_line(monkeypatch):
    calls = []
    split = measured_table._split
    monkeypatch.setattr(
        measured_table, "_split", lambda *a: calls.append(1) or split(*a)
    )
    n = 5000
    rows = "".join(f"{400 + i},0.1,0.2\n" for i in range(n))
    m = parse_measured("# provenance\nwl,R,T\n" + rows)
    assert len(m.wavelength_nm) == n
    assert len(calls) <= n + 2


def test_a_spectrum_csv_with_both_faces_still_reads_as_two_faces():
    s = phyllo.spectrum(
        phyllo.Leaf.preset("soybean-0219-dorsiventral"),
        side="both",
        wavelengths_nm=[450.0, 550.0, 800.0],
        estimator="exact",
    )
    text = s.to_csv()
    assert text.splitlines()[0] == (
        "side,wavelength_nm,reflectance,reflectance_se,transmittance,"
        "transmittance_se,absorptance,absorptance_se"
    )
    faces = parse_measured_faces(text, "dv")
    assert faces.sides == ("adaxial", "abaxial")
    for side in faces.sides:
        np.testing.assert_allclose(faces.face(side).reflectance, s[side].reflectance)
        np.testing.assert_allclose(
            faces.face(side).transmittance, s[side].transmittance
        )


def _percent_file(path):
    """LOPEX93 soybean every 100 nm as a spectrometer might write it: its own
    names, semicolons, percent."""
    m = lopex("soybean").select(np.arange(400.0, 2501.0, 100.0))
    rows = "".join(
        f"{w:g};{100 * r:.4f};{100 * t:.4f}\n"
        for w, r, t in zip(m.wavelength_nm, m.reflectance, m.transmittance)
    )
    path.write_text("# soybean in percent\nLambda;Refl %;Trans %\n" + rows)
    return m


def test_invert_threads_the_mapping_and_percent(tmp_path):
    f = tmp_path / "pct.csv"
    m = _percent_file(f)
    columns = {"wl": "Lambda", "R": "Refl %", "T": "Trans %"}
    fit = invert(str(f), model="abmb", columns=columns, percent=True)
    ref = invert(m, model="abmb")
    for k, v in ref.values.items():
        assert fit.values[k] == pytest.approx(v, rel=1e-3), k
    both = invert(
        {"adaxial": f},
        model="abmb",
        columns="wl=Lambda,R=Refl %,T=Trans %",
        percent=True,
    )
    assert both.values == pytest.approx(fit.values, rel=1e-9)
    with pytest.raises(ValueError, match="looks like percent") as e:
        invert(str(f), model="abmb", columns=columns)
    assert "pass percent=True" in str(e.value)
    with pytest.raises(ValueError, match="invalid percent: no measured CSV file"):
        invert(m, model="abmb", percent=True)
    with pytest.raises(ValueError, match="invalid columns: no measured CSV file"):
        invert("lopex:soybean", model="abmb", columns={"wl": "x"})
    with pytest.raises(ValueError, match="invalid columns: unknown key 'x'"):
        invert(m, model="abmb", columns={"x": "y"})


def test_the_command_line_takes_columns_and_percent(tmp_path):
    f = tmp_path / "pct.csv"
    _percent_file(f)
    out = tmp_path / "fit.json"
    base = ["--model", "abmb", "--measured", str(f), "--wavelengths", "400:2500:200"]
    p = _cli(*base, "--columns", "wl=Lambda,R=Refl %,T=Trans %", "--percent")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["name"] == "pct"
    cases = [
        (
            ["--columns", "wl=Lambda,R=Refl %,T=Trans %"],
            (
                "invalid reflectance: 3.71 on line 3 of pct looks like percent "
                "(allowed: fractions 0-1; pass --percent or divide by 100)"
            ),
        ),
        (
            ["--columns", "wl=Lambda,R=Refl", "--percent"],
            (
                'invalid --columns: reflectance="Refl" is not a column of pct (its 3 '
                'semicolon-separated columns: "Lambda", "Refl %", "Trans %"; '
                "allowed: one of them)"
            ),
        ),
        (["--columns", "lam=Lambda"], "invalid --columns: unknown key 'lam'"),
        (["--percent"], "no reflectance or transmittance column in the header"),
    ]
    for args, message in cases:
        p = _cli(*base, "--out", str(out), *args)
        assert p.returncode == 2, (args, p.stderr)
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], (args, p.stderr)
        assert not out.exists()
    p = _cli("--model", "abmb", "--measured", "lopex:soybean", "--percent")
    assert p.returncode == 2 and "invalid --percent: no measured CSV" in p.stderr
    help_text = _cli("--help").stdout
    assert "--columns KEY=COLUMN,..." in help_text and "--percent" in help_text


def test_compare_takes_columns_and_refuses_a_missing_one(tmp_path):
    f = tmp_path / "pct.csv"
    _percent_file(f)
    p = _cli(
        "--measured",
        str(tmp_path),
        "--columns",
        "wl=Lambda,R=Refl",
        "--no-prospect",
        module="phyllo.compare",
    )
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "invalid --columns: reflectance=" in lines[0]
    p = _cli(
        "--measured",
        str(tmp_path),
        "--columns",
        "wl=Lambda,R=Refl %,T=Trans %",
        "--no-prospect",
        module="phyllo.compare",
    )
    assert p.returncode == 2 and "pass --percent" in p.stderr, p.stderr
