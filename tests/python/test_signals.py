"""SIGINT and SIGTERM stop the package's command lines (``python -m phyllo.render``,
``phyllo.export``, ``phyllo.canopy``, and the same through the ``phyllo`` binary, which
becomes the Python process): one line on stderr, exit status 130 or 143, no file
written, an existing ``--out`` as it was, and no process of theirs left running.

Each run is started in a temporary directory, given work for several seconds, and
signalled after about a second and a half."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

#: Seconds between the start and the signal: past the imports, inside the work.
DELAY_S = 1.5


def _children(pid: int) -> set[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    out = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if int(fields[1]) == pid:
                out.add(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _signalled(argv: list[str], cwd: Path, signum: int) -> tuple[int, str, set[int]]:
    """Run ``argv`` in ``cwd``, send ``signum`` after :data:`DELAY_S`, and return the
    exit status, stderr and the children it had just before the signal."""
    p = subprocess.Popen(
        argv,
        cwd=cwd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(DELAY_S)
    assert p.poll() is None, "the run ended before the signal: give it more work"
    children = _children(p.pid)
    p.send_signal(signum)
    try:
        _, err = p.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill()
        p.communicate()
        raise
    return p.returncode, err, children


def _phyllo_cli() -> str:
    cli = shutil.which("phyllo") or os.path.join(
        os.path.dirname(sys.executable), "phyllo"
    )
    if not os.access(cli, os.X_OK):
        pytest.skip("the phyllo CLI is not built")
    return cli


def _launch(how: str, module: str) -> list[str]:
    if how == "python":
        return [sys.executable, "-m", f"phyllo.{module}"]
    return [_phyllo_cli(), module]


def _render_args(tmp_path: Path) -> list[str]:
    pytest.importorskip("mitsuba")
    # Minutes of rendering in the scalar variant.
    return ["--preset", "soybean-1997", "--out", "leaf.png", "--spp", "256"]


def _export_args(tmp_path: Path) -> list[str]:
    pytest.importorskip("colour")
    # A BDF table of 4 x 10^6 rays per incidence and side: tens of seconds.
    return ["--preset", "soybean-1997", "--out", "out", "--bdf-rays", "4000000"]


def _canopy_args(tmp_path: Path) -> list[str]:
    pytest.importorskip("prosail")
    # Two exact spectra of 2101 wavelengths, then a soil file of two million rows
    # to read: seconds of work whatever the machine.
    rows = "\n".join(f"{400 + i * 0.001:.3f},0.2" for i in range(2_000_000))
    (tmp_path / "soil.csv").write_text("wavelength_nm,reflectance\n" + rows + "\n")
    return [
        "--preset", "soybean-0219", "--lai", "3", "--leaf-sides", "mean",
        "--soil", "soil.csv", "--out", "canopy.csv", "--plot", "canopy.png",
    ]  # fmt: skip


ARGS = {"render": _render_args, "export": _export_args, "canopy": _canopy_args}

#: What each run may write: the files that are there before it starts.
OLD = {
    "render": {"leaf.png": b"old png"},
    "export": {"out/index.json": b"old index"},
    "canopy": {"canopy.csv": b"old csv"},
}


@pytest.mark.parametrize("how", ["python", "phyllo"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["INT", "TERM"])
@pytest.mark.parametrize("module", ["render", "export", "canopy"])
def test_a_signal_stops_the_command_in_one_line_writing_nothing(
    tmp_path, module, signum, how
):
    args = ARGS[module](tmp_path)
    before = {}
    for name, data in OLD[module].items():
        (tmp_path / name).parent.mkdir(exist_ok=True)
        (tmp_path / name).write_bytes(data)
    before = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    code, err, children = _signalled(_launch(how, module) + args, tmp_path, signum)
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 128 + signum, err
    assert len(lines) == 1 and "interrupted" in lines[0], err
    assert lines[0].startswith(f"phyllo {module}: ")
    after = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    assert after == before
    for name, data in OLD[module].items():
        assert (tmp_path / name).read_bytes() == data
    time.sleep(0.5)
    assert not [c for c in children if _alive(c)]


def test_a_signal_swallowed_by_a_callback_is_raised_again(capsys):
    import weakref

    from phyllo._utils import run_command

    class Thing:
        pass

    def body() -> int:
        thing = Thing()
        # Python ignores exceptions raised in weakref callbacks (importlib's module
        # locks use them): the signal's exception is lost there at first.
        ref = weakref.ref(thing, lambda _: os.kill(os.getpid(), signal.SIGTERM))
        del thing
        assert ref() is None
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            time.sleep(0.01)
        return 0

    start = time.monotonic()
    assert run_command("phyllo test", body) == 143
    assert time.monotonic() - start < 5.0
    err = capsys.readouterr().err
    assert err == "phyllo test: interrupted; nothing written\n"
