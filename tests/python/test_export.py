"""Exports of a spectrum: CSV and JSON as the CLI writes them, and pandas."""

import csv
import io
import json
import os

import numpy as np
import pytest

import phyllo
from phyllo.spectrophotometer import CSV_COLUMNS

CLI_RESULT_KEYS = [
    "side",
    "wavelength_nm",
    "reflectance",
    "reflectance_se",
    "transmittance",
    "transmittance_se",
    "absorptance",
    "absorptance_se",
    "rays",
]


def test_csv_round_trips_exactly(small_spectrum, tmp_path):
    path = tmp_path / "soy.csv"
    text = small_spectrum.to_csv(path)
    assert path.read_text() == text
    assert [p.name for p in tmp_path.iterdir()] == ["soy.csv"]  # no temporary left
    assert path.stat().st_mode & 0o777 == 0o644  # a new file, as the CLI makes it
    rows = list(csv.DictReader(io.StringIO(text)))
    assert list(rows[0]) == list(CSV_COLUMNS)
    assert len(rows) == 10
    table = np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding="utf-8")
    for side in small_spectrum.sides:
        got = table[table["side"] == side]
        s = small_spectrum[side]
        for c in CSV_COLUMNS[1:]:
            np.testing.assert_array_equal(got[c], getattr(s, c))


def test_csv_numbers_are_written_as_the_cli_writes_them(small_spectrum):
    first = small_spectrum.to_csv().splitlines()[1]
    assert first.startswith("adaxial,450,")  # Rust's Display: no ".0"
    values = [400.0, 0.1, 1e-7, float("nan")]
    side = phyllo.SideSpectrum(
        "adaxial", values, values, values, values, values, values, values
    )
    spec = phyllo.Spectrum(small_spectrum.leaf, small_spectrum.instrument, [side])
    cells = [row.split(",")[1] for row in spec.to_csv().splitlines()[1:]]
    assert cells == ["400", "0.1", "0.0000001", "NaN"]


def test_texts_are_the_core_writers(small_spectrum, tmp_path):
    assert small_spectrum.to_text("csv") == small_spectrum.to_csv()
    text = small_spectrum.to_text("json")
    assert text.endswith("}\n") and text.startswith('{\n  "leaf": {')
    assert json.loads(text) == small_spectrum.to_json()
    small_spectrum.save(tmp_path / "s.json")
    small_spectrum.save(tmp_path / "s.txt", format="csv")
    assert (tmp_path / "s.json").read_text() == text
    assert (tmp_path / "s.txt").read_text() == small_spectrum.to_csv()
    with pytest.raises(ValueError, match="format"):
        small_spectrum.to_text("xml")


def test_json_is_the_clis_object(small_spectrum):
    obj = small_spectrum.to_json()
    assert list(obj) == ["leaf", "instrument", "results"]
    assert [r["side"] for r in obj["results"]] == ["adaxial", "abaxial"]
    for r in obj["results"]:
        assert list(r) == CLI_RESULT_KEYS
        assert all(isinstance(v, float) for v in r["reflectance"])
    text = json.dumps(obj)  # plain Python values only
    again = phyllo.Spectrum.from_json(text)
    for a, b in zip(small_spectrum, again):
        for f in (
            "wavelength_nm",
            "reflectance",
            "transmittance_se",
            "absorptance",
            "absorptance_se",
        ):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert (
        again.leaf == small_spectrum.leaf
        and again.instrument == small_spectrum.instrument
    )


@pytest.mark.parametrize(
    "obj, words",
    [
        ("[1, 2]", ["a JSON object"]),
        ("{", ["not JSON"]),
        ('{"leaf": {}, "instrument": {}}', ["results"]),
        (
            '{"leaf": {}, "instrument": {}, "results": [{"side": "top"}]}',
            ["missing key"],
        ),
    ],
)
def test_bad_json_is_a_value_error(obj, words):
    with pytest.raises(ValueError) as info:
        phyllo.Spectrum.from_json(obj)
    for w in words:
        assert w in str(info.value)


def test_pandas_frame_is_long_format(small_spectrum):
    pd = pytest.importorskip("pandas")
    df = small_spectrum.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == list(CSV_COLUMNS)
    assert CSV_COLUMNS[-1] == "absorptance_se"
    assert len(df) == 10
    ab = df[df["side"] == "abaxial"]
    np.testing.assert_array_equal(
        ab["reflectance"].to_numpy(), small_spectrum["abaxial"].reflectance
    )


def test_pandas_missing_is_a_clear_import_error(small_spectrum, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_pandas(name, *args, **kwargs):
        if name == "pandas" or name.startswith("pandas."):
            raise ImportError("No module named 'pandas'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    with pytest.raises(ImportError, match=r"phyllo\[pandas\]"):
        small_spectrum.to_pandas()


def test_every_extension_symbol_has_a_type_stub():
    from phyllo import _phyllo

    with open(os.path.join(os.path.dirname(_phyllo.__file__), "_phyllo.pyi")) as f:
        stub = f.read()
    public = [n for n in dir(_phyllo) if not n.startswith("_")] + ["__version__"]
    for name in public:
        assert (
            f"def {name}(" in stub or f"class {name}" in stub or f"{name}:" in stub
        ), name
    for name in [n for n in dir(_phyllo.Leaf) if not n.startswith("_")]:
        assert f"def {name}(" in stub, name
