"""Whether Mitsuba's LLVM variant renders is decided by a test render in a subprocess
(phyllo._llvm): a libLLVM that cannot render (a file that is no library; Debian 12's
libLLVM-15, which loads and then aborts at the first kernel) is found out without
harm to the caller, and `phyllo render` then falls back to scalar_spectral in one line
(exit 0, a PNG) or, asked for llvm_ad_spectral, refuses in one line (exit 2). It never
aborts (exit 134)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from phyllo import _llvm

pytest.importorskip(
    "mitsuba", reason="mitsuba is not installed: pip install 'phyllo[mitsuba]'"
)

#: Debian's libllvm15: it loads, Dr.Jit reports an LLVM backend, and compiling a
#: kernel aborts the process (LLVM ERROR: Cannot select: ... fmaximum).
LIBLLVM_15 = "/usr/lib/x86_64-linux-gnu/libLLVM-15.so.1"
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(params=["not-a-library", "libLLVM-15"])
def bad_libllvm(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """A DRJIT_LIBLLVM_PATH with which llvm_ad_spectral cannot render."""
    if request.param == "libLLVM-15":
        if not os.path.exists(LIBLLVM_15):
            pytest.skip(f"{LIBLLVM_15} is not installed (Debian's libllvm15)")
        return LIBLLVM_15
    fake = tmp_path / "libLLVM-fake.so"
    fake.write_text("this is a text file, not a shared library\n")
    return str(fake)


def _one_line(text: str) -> str:
    lines = [line for line in text.splitlines() if line.strip()]
    assert len(lines) == 1, text
    return lines[0]


def test_probe_finds_out_a_libllvm_that_cannot_render(bad_libllvm, monkeypatch):
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", bad_libllvm)
    verdict = _llvm.probe()
    assert not verdict.usable
    assert verdict.libllvm_path == bad_libllvm
    assert verdict.reason and "\n" not in verdict.reason
    if bad_libllvm == LIBLLVM_15:
        assert verdict.version is not None and verdict.version.startswith("15.")
        assert "LLVM ERROR" in verdict.reason and "aborted" in verdict.reason
    else:
        assert "cannot load libLLVM" in verdict.reason and bad_libllvm in verdict.reason
    # remembered per value of DRJIT_LIBLLVM_PATH: no second subprocess
    assert _llvm.probe() is verdict


def test_probe_follows_drjit_libllvm_path(tmp_path, monkeypatch):
    """The verdict belongs to the variable's value: another value, another probe."""
    fake = tmp_path / "other.so"
    fake.write_text("no library either\n")
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(fake))
    verdict = _llvm.probe()
    assert verdict.libllvm_path == str(fake) and str(fake) in verdict.reason
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH")
    assert _llvm.libllvm_path() in (None, _llvm.DEBIAN_LIBLLVM)
    assert _llvm.probe().libllvm_path == _llvm.libllvm_path()


def test_probe_command_line_says_why_in_one_line(bad_libllvm):
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=bad_libllvm)
    r = subprocess.run(
        [sys.executable, "-m", "phyllo._llvm"],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert r.returncode == 1, r
    line = _one_line(r.stdout)
    assert line.startswith("llvm_ad_spectral cannot render here: "), line
    assert r.stderr == ""


def _phyllo_render(tmp_path: Path, libllvm: str, *args: str):
    """`phyllo render` (the CLI where built, else python -m phyllo.render) of a tiny
    picture, with DRJIT_LIBLLVM_PATH=libllvm."""
    cli = shutil.which("phyllo") or str(ROOT / ".venv" / "bin" / "phyllo")
    if os.access(cli, os.X_OK):
        command = [cli, "render"]
    else:
        command = [sys.executable, "-m", "phyllo.render"]
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=libllvm, PHYLLO_PYTHON=sys.executable)
    return subprocess.run(
        [
            *command,
            "--preset",
            "soybean-1997",
            "--spp",
            "1",
            "--resolution",
            "32x24",
            "--out",
            "x.png",
            *args,
        ],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        check=False,
    )


def test_render_falls_back_to_scalar_in_one_line(bad_libllvm, tmp_path):
    r = _phyllo_render(tmp_path, bad_libllvm)
    assert r.returncode == 0, r  # not 134: nothing aborted
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    fallback = [line for line in lines if "using scalar_spectral" in line]
    assert len(fallback) == 1 and "cannot render here" in fallback[0], r.stderr
    # besides it, only the usual summary ("rendered ...: ..., scalar_spectral, ...")
    others = [line for line in lines if line not in fallback]
    assert len(others) == 1 and "scalar_spectral" in others[0], r.stderr
    png = tmp_path / "x.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert r.stdout.strip() == str(png)


def test_render_refuses_an_llvm_variant_that_cannot_render(bad_libllvm, tmp_path):
    r = _phyllo_render(tmp_path, bad_libllvm, "--variant", "llvm_ad_spectral")
    assert r.returncode == 2, r
    line = _one_line(r.stderr)
    assert line.startswith("phyllo render: invalid variant: 'llvm_ad_spectral'"), line
    assert "cannot render here" in line and "scalar_spectral" in line
    assert not (tmp_path / "x.png").exists()
