"""`phyllo render` and `phyllo export` hand their arguments to `python -m
phyllo.render` / `python -m phyllo.export` with the package's interpreter, and pass
its exit status and streams through unchanged (skipped without the CLI)."""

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


@pytest.mark.parametrize("command", ["render", "export"])
def test_help_is_the_python_modules(command):
    r = run(command, "--help")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"usage: phyllo {command}")
    assert "--preset" in r.stdout and "--out" in r.stdout


@pytest.mark.parametrize("command", ["render", "export"])
def test_bad_input_is_one_line_and_exit_2(command, tmp_path):
    out = tmp_path / ("x.png" if command == "render" else "out")
    r = run(command, "--preset", "no-such-leaf", "--out", str(out))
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
