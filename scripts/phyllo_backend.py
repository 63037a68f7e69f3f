"""The build backend of the ``phyllo`` wheel: maturin's, plus the ``phyllo`` binary.

maturin builds one Rust artifact per wheel (here the extension ``phyllo._phyllo``
of crates/phyllo-py) and cannot also build a binary target into it (maturin issue
368). So the command-line tool of crates/phyllo-cli is built with cargo first and
placed in maturin's default data directory of the module, ``phyllo._phyllo.data/``,
under ``scripts/``: maturin copies that into the wheel's ``.data/scripts``, which
installers put beside the interpreter (a virtual environment's ``bin/``), where the
binary finds the ``python`` it forwards ``render``, ``export``, ``canopy``, ``serve``
and ``--plot`` to. Beside it, under ``platlib/phyllo/data/``, go the measured LOPEX93
spectra of crates/phyllo-core/data/lopex (and that folder's README with their
provenance), which installers put in the package as ``phyllo/data/lopex`` for the
modules that read them as files (``phyllo.serve``; an editable install reads them
from the checkout). The directory exists only while a wheel is built, so ``maturin
develop`` and a bare ``maturin build`` never pick up stale files (a bare ``maturin
build`` makes the wheel without the binary and the data).

pyproject.toml names this module as its PEP 517 backend (``backend-path``), so
``pip install .``, ``pip wheel`` and a build from the sdist all get the binary;
``scripts/wheel.sh`` runs it as a script (``python scripts/phyllo_backend.py wheel
OUT_DIR [--sdist]``) with maturin's own command line.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import maturin
from maturin import (  # noqa: F401  (the PEP 517 hooks served as maturin serves them)
    build_sdist,
    get_requires_for_build_editable,
    get_requires_for_build_sdist,
    get_requires_for_build_wheel,
    prepare_metadata_for_build_editable,
    prepare_metadata_for_build_wheel,
)

ROOT = Path(__file__).resolve().parent.parent
#: maturin's default data directory for the module ``phyllo._phyllo``.
DATA = ROOT / "phyllo._phyllo.data"
BINARY = "phyllo.exe" if os.name == "nt" else "phyllo"


def cargo() -> str:
    found = shutil.which("cargo") or shutil.which(
        "cargo", path=str(Path.home() / ".cargo/bin")
    )
    if found is None:
        raise RuntimeError("building phyllo needs cargo (Rust): https://rustup.rs")
    return found


#: The core's data files that the wheel also carries as package data.
LOPEX = ROOT / "crates" / "phyllo-core" / "data" / "lopex"


@contextlib.contextmanager
def staged_cli() -> Iterator[Path]:
    """Build the ``phyllo`` binary and stage it, and the LOPEX93 spectra, for the
    wheel while the block runs."""
    subprocess.run(
        [cargo(), "build", "--release", "--locked", "-p", "phyllo-cli"],
        cwd=ROOT,
        check=True,
        stdout=sys.stderr,
    )
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    built = target / "release" / BINARY
    scripts = DATA / "scripts"
    shutil.rmtree(DATA, ignore_errors=True)
    scripts.mkdir(parents=True)
    try:
        shutil.copy2(built, scripts / BINARY)
        data = DATA / "platlib" / "phyllo" / "data"
        shutil.copytree(LOPEX, data / "lopex")
        shutil.copy2(LOPEX.parent / "README.md", data / "README.md")
        yield scripts / BINARY
    finally:
        shutil.rmtree(DATA, ignore_errors=True)


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    """PEP 517: maturin's wheel with the ``phyllo`` binary in its scripts."""
    with staged_cli():
        return maturin.build_wheel(wheel_directory, config_settings, metadata_directory)


def build_editable(wheel_directory, config_settings=None, metadata_directory=None):
    """PEP 660: maturin's editable wheel with the ``phyllo`` binary in its scripts."""
    with staged_cli():
        return maturin.build_editable(
            wheel_directory, config_settings, metadata_directory
        )


def main(argv: list[str]) -> int:
    """``wheel OUT_DIR [--sdist]``: the release wheel (and the sdist) by maturin's
    command line, with the staged binary; prints the wheel's path."""
    if len(argv) < 2 or argv[0] != "wheel" or argv[2:] not in ([], ["--sdist"]):
        print("usage: phyllo_backend.py wheel OUT_DIR [--sdist]", file=sys.stderr)
        return 2
    out = Path(argv[1]).resolve()
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("phyllo-*"):
        old.unlink()
    maturin_cli = (
        shutil.which("maturin", path=str(Path(sys.executable).parent)) or "maturin"
    )
    with staged_cli():
        built = subprocess.run(
            [
                maturin_cli,
                "build",
                "--release",
                "--locked",
                "--quiet",
                "--out",
                str(out),
            ],
            cwd=ROOT,
            check=False,
            stdout=sys.stderr,
            stderr=subprocess.PIPE,
            text=True,
        )
    # maturin warns that pip will not use it, since the build backend is this module
    # (which does use it).
    for line in built.stderr.splitlines():
        if "`build-backend` in pyproject.toml is not set to `maturin`" not in line:
            print(line, file=sys.stderr)
    if built.returncode != 0:
        return built.returncode
    if argv[2:]:
        # Not `maturin build --sdist`, which builds its wheel from the sdist instead.
        subprocess.run(
            [maturin_cli, "sdist", "--out", str(out)],
            cwd=ROOT,
            check=True,
            stdout=sys.stderr,
        )
    for built in sorted(out.glob("phyllo-*")):
        print(built)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
