"""The bindings and the CLI are thin layers over the same core call: for the same
arguments they write the same CSV and the same JSON (the CLI is part of the install:
a missing or failing one fails them)."""

import json
import os
import shutil
import subprocess

import pytest

import phyllo

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _cli():
    for cand in (
        shutil.which("phyllo"),
        os.path.join(ROOT, "target", "release", "phyllo"),
        os.path.join(ROOT, "target", "debug", "phyllo"),
    ):
        if cand and os.access(cand, os.X_OK):
            return cand
    pytest.fail(
        "the phyllo CLI is not on PATH nor in target/ (scripts/setup.sh builds it)"
    )


ARGS = ["--preset", "soybean-1997", "--side", "both", "--wavelengths", "500:600:50"]
ARGS += [
    "--rays",
    "20000",
    "--seed",
    "9",
    "--incidence",
    "20",
    "--source",
    "collimated",
]


def _run(*extra):
    r = subprocess.run(
        [_cli(), "spectrum", *ARGS, *extra],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, f"phyllo spectrum {' '.join(extra)}: {r.stderr.strip()}"
    return r.stdout


@pytest.fixture(scope="module")
def python_spectrum():
    return phyllo.spectrum(
        phyllo.Leaf.preset("soybean-1997"),
        side="both",
        wavelengths_nm=[500, 550, 600],
        rays=20_000,
        seed=9,
        incidence_deg=20.0,
        source="collimated",
    )


def test_csv_is_the_clis_byte_for_byte(python_spectrum):
    assert python_spectrum.to_csv() == _run("--format", "csv")


def test_json_is_the_clis_object(python_spectrum):
    assert python_spectrum.to_json() == json.loads(_run("--format", "json"))
