"""Where a command's table goes: ``--out FILE`` writes it, ``--out -`` prints it,
and without ``--out`` it is printed unless another output (``--plot``,
``--out-leaf``) was asked for; several fits are one JSON document (an array), JSON
Lines only as ``--format jsonl`` or an ``--out`` ending in ``.jsonl``."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import phyllo


def _phyllo() -> str:
    here = Path(sys.executable).parent / "phyllo"
    return str(here) if here.exists() else (shutil.which("phyllo") or "phyllo")


def _run(*args, cwd):
    return subprocess.run(
        [_phyllo(), *args], capture_output=True, text=True, check=False, cwd=cwd
    )


@pytest.mark.parametrize(
    "command",
    [
        ["interactions", "--preset", "soybean-1997", "--rays", "2000"],
        ["gonio", "--preset", "soybean-1997", "--rays", "2000", "--wavelength", "550"],
        ["spectrum", "--preset", "soybean-1997", "--wavelengths", "450,550"],
    ],
)
def test_plot_alone_prints_no_table_and_out_dash_prints_it(command, tmp_path):
    pytest.importorskip("matplotlib")
    alone = _run(*command, "--plot", "a.png", cwd=tmp_path)
    assert alone.returncode == 0, alone.stderr
    assert alone.stdout == "" and (tmp_path / "a.png").stat().st_size > 0
    both = _run(*command, "--plot", "b.png", "--out", "-", cwd=tmp_path)
    plain = _run(*command, cwd=tmp_path)
    assert both.returncode == plain.returncode == 0
    assert both.stdout == plain.stdout != ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.png"]


def _two_spectra(folder: Path) -> None:
    leaf = phyllo.Leaf.preset("soybean-1997")
    w = np.arange(400.0, 701.0, 20.0)
    for i, chl in enumerate((30.0, 50.0)):
        s = phyllo.spectrum(
            leaf.replace(chlorophyll_ug_cm2=chl), wavelengths_nm=w, estimator="exact"
        )["adaxial"]
        rows = "".join(
            f"{x:g},{float(r)!r},{float(t)!r}\n"
            for x, r, t in zip(w, s.reflectance, s.transmittance)
        )
        (folder / f"leaf{i}.csv").write_text(
            "wavelength_nm,reflectance,transmittance\n" + rows
        )


def _timeless(fits):
    """The fits less the seconds they took (the one field two runs differ in)."""
    return [{k: v for k, v in f.items() if k != "seconds"} for f in fits]


def test_several_fits_are_one_json_array_or_json_lines(tmp_path):
    pytest.importorskip("scipy")
    data = tmp_path / "spectra"
    data.mkdir()
    _two_spectra(data)
    args = ["invert", "--model", "abm97", "--measured", str(data)]
    one_doc = _run(*args, cwd=tmp_path)
    assert one_doc.returncode == 0, one_doc.stderr
    fits = json.loads(one_doc.stdout)
    assert isinstance(fits, list) and len(fits) == 2
    chl = [f["values"]["chlorophyll_ug_cm2"] for f in fits]
    assert [f["name"] for f in fits] == ["leaf0", "leaf1"] and chl[0] < chl[1]
    lines = _run(*args, "--format", "jsonl", cwd=tmp_path)
    assert _timeless(json.loads(x) for x in lines.stdout.splitlines()) == _timeless(
        fits
    )
    assert _run(*args, "--out", "fits.jsonl", cwd=tmp_path).stdout == ""
    kept = (tmp_path / "fits.jsonl").read_text().splitlines()
    assert _timeless(json.loads(x) for x in kept) == _timeless(fits)
    single = _run(*args[:-1], str(data / "leaf0.csv"), cwd=tmp_path)
    one = json.loads(single.stdout)
    for key in ("leaf", "values", "uncertainty", "rms", "results"):
        assert one[key] == fits[0][key], key
