"""`phyllo render`, `phyllo export` and `phyllo canopy` become `python -m
phyllo.render` / `phyllo.export` / `phyllo.canopy` with the package's interpreter
and their arguments, so the exit status and streams are the module's (skipped
without the CLI)."""

import os
import subprocess
import sys

import pytest

from test_cli_agreement import _cli


def run(*args: str, tmp_path=None) -> subprocess.CompletedProcess:
    env = dict(os.environ, PHYLLO_PYTHON=sys.executable)
    return subprocess.run(
        [_cli(), *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        check=False,
    )


@pytest.mark.parametrize("command", ["render", "export", "canopy"])
def test_help_is_the_python_modules(command):
    r = run(command, "--help")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"usage: phyllo {command}")
    assert "--preset" in r.stdout and "--out" in r.stdout


@pytest.mark.parametrize("command", ["render", "export", "canopy"])
def test_bad_input_is_one_line_and_exit_2(command, tmp_path):
    out = tmp_path / {"render": "x.png", "export": "out", "canopy": "c.csv"}[command]
    more = ["--lai", "3"] if command == "canopy" else []
    r = run(command, "--preset", "no-such-leaf", "--out", str(out), *more)
    assert r.returncode == 2
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "no-such-leaf" in lines[0] and "soybean-1997" in lines[0]
    assert "Traceback" not in r.stderr
    assert not out.exists()


def test_export_writes_through_the_cli(tmp_path):
    out = tmp_path / "soy"
    r = run(
        "export", "--preset", "soybean-1997", "--out", str(out), "--what", "spectra"
    )
    assert r.returncode == 0, r.stderr
    names = sorted(os.listdir(out))
    assert "soybean-1997-adaxial-reflectance.spd" in names
    assert "soybean-1997-spectra.csv" in names
