"""Figures: Spectrum.plot and `python -m phyllo.plot` (the CLI's --plot)."""

import json
import subprocess
import sys

import pytest

import phyllo

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_plot_writes_a_png(small_spectrum, tmp_path):
    pytest.importorskip("matplotlib")
    path = tmp_path / "soy.png"
    fig = small_spectrum.plot(path)
    data = path.read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > 10_000
    assert [p.name for p in tmp_path.iterdir()] == ["soy.png"]
    r_ax, t_ax = fig.axes
    assert r_ax.get_ylabel() == "Reflectance" and t_ax.get_ylabel() == "Transmittance"
    assert "wavelength (nm)" in r_ax.get_xlabel()
    styles = {line.get_label(): line.get_linestyle() for line in r_ax.get_lines()}
    assert styles == {"adaxial": "-", "abaxial": "--"}


def test_plot_draws_into_given_axes(small_spectrum):
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    fig = Figure()
    axes = fig.subplots(1, 2)
    assert small_spectrum.plot(ax=axes) is fig
    assert len(axes[0].get_lines()) == 2
    with pytest.raises(ValueError, match="ax"):
        small_spectrum.plot(ax=[axes[0]])


def _run_module(*args):
    return subprocess.run(
        [sys.executable, "-m", "phyllo.plot", *map(str, args)],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_module_plots_the_clis_json(small_spectrum, tmp_path):
    pytest.importorskip("matplotlib")
    src = tmp_path / "soy.json"
    obj = small_spectrum.to_json()
    obj["results"][0]["reflectance_se"][0] = None  # serde_json writes NaN as null
    src.write_text(json.dumps(obj, indent=2))
    out = tmp_path / "soy.png"
    r = _run_module("spectrum", src, out)
    assert r.returncode == 0, r.stderr
    assert out.read_bytes().startswith(PNG_MAGIC)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["soy.json", "soy.png"]


@pytest.mark.parametrize(
    "make_args, words",
    [
        (lambda d: ["spectrum", d / "missing.json", d / "x.png"], ["missing.json"]),
        (lambda d: ["spectrum", d / "bad.json", d / "x.png"], ["bad.json"]),
        (lambda d: ["spectrum", d / "list.json", d / "x.png"], ["a JSON object"]),
        (
            lambda d: ["spectrum", d / "good.json", d / "no" / "x.png"],
            ["does not exist"],
        ),
        (lambda d: ["spectrum", d / "good.json", d / "x.nope"], ["x.nope", "nope"]),
        (lambda d: ["brdf", d / "list.json", d / "x.png"], ["usage"]),
        (lambda d: ["spectrum"], ["usage"]),
    ],
)
def test_module_bad_input_exits_2_with_one_line(
    small_spectrum, tmp_path, make_args, words
):
    (tmp_path / "good.json").write_text(json.dumps(small_spectrum.to_json()))
    (tmp_path / "bad.json").write_text("{ nope")
    (tmp_path / "list.json").write_text("[1, 2]")
    r = _run_module(*make_args(tmp_path))
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    for w in words:
        assert w in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "bad.json",
        "good.json",
        "list.json",
    ]


def test_leaf_round_trip_through_plot_json_keeps_the_leaf(small_spectrum):
    again = phyllo.Spectrum.from_json(small_spectrum.to_json())
    assert phyllo.Leaf(**again.leaf) == phyllo.Leaf.preset("soybean-1997")
