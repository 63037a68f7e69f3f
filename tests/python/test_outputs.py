"""The package's one writer follows the command line's rules: a regular file is
replaced atomically and keeps its permissions (a new one is 0644), a symbolic link
is followed (its target replaced, the link kept), a named pipe or a device is
written in place and never replaced; output paths are checked before any work
with one line. Special files are made inside the test's temporary directory only."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import threading

import numpy as np
import pytest

import phyllo
from phyllo._utils import OutputFile, check_output_dir, write_file, write_files


def test_a_new_file_is_0644_and_no_temporary_is_left(tmp_path, small_spectrum):
    path = tmp_path / "s.csv"
    text = small_spectrum.to_csv(path)
    assert path.read_text() == text
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    assert os.listdir(tmp_path) == ["s.csv"]


def test_an_existing_file_keeps_its_mode(tmp_path, small_spectrum):
    path = tmp_path / "s.csv"
    path.write_text("old")
    path.chmod(0o600)
    small_spectrum.to_csv(path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert path.read_text() == small_spectrum.to_csv()


def test_a_symbolic_link_is_followed_and_kept(tmp_path, small_spectrum):
    target = tmp_path / "real.csv"
    target.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to("real.csv")
    small_spectrum.to_csv(link)
    assert link.is_symlink() and os.readlink(link) == "real.csv"
    assert target.read_text() == small_spectrum.to_csv()
    assert sorted(os.listdir(tmp_path)) == ["link.csv", "real.csv"]


def test_a_named_pipe_is_written_in_place(tmp_path, small_spectrum):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()))
    reader.start()
    text = small_spectrum.to_csv(fifo)
    reader.join(timeout=10)
    assert got == [text.encode()]
    assert stat.S_ISFIFO(fifo.lstat().st_mode)
    assert os.listdir(tmp_path) == ["pipe"]


def test_a_device_node_is_written_in_place(tmp_path, small_spectrum):
    null = tmp_path / "null"
    try:
        os.mknod(null, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    except (PermissionError, OSError) as e:
        pytest.skip(f"cannot make a device node here: {e}")
    small_spectrum.to_csv(null)
    small_spectrum.save(null, format="json")
    assert stat.S_ISCHR(null.lstat().st_mode)
    assert os.listdir(tmp_path) == ["null"]


def test_several_files_are_renamed_only_once_all_are_written(tmp_path):
    (tmp_path / "a").write_text("old a")
    outs = [OutputFile("a", tmp_path / "a"), OutputFile("b", tmp_path / "b")]

    def files():
        yield outs[0], b"new a"
        raise OSError("disk full")

    with pytest.raises(OSError):
        write_files(files())
    assert sorted(os.listdir(tmp_path)) == ["a"]
    assert (tmp_path / "a").read_text() == "old a"
    write_files(zip(outs, [b"new a", b"new b"]))
    assert (tmp_path / "a").read_text() == "new a"
    assert (tmp_path / "b").read_text() == "new b"


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda d: d, ["a directory"]),
        (lambda d: d / "no-such-dir" / "x.png", ["does not exist"]),
    ],
)
def test_a_bad_output_path_is_one_line_before_any_work(
    tmp_path, small_spectrum, make, words
):
    path = make(tmp_path)
    with pytest.raises(ValueError) as e:
        write_file(path, b"x", field="out")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("invalid out: ")
    assert all(w in msg for w in words), msg
    for call in (small_spectrum.to_csv, small_spectrum.save, small_spectrum.plot):
        with pytest.raises(ValueError) as e:
            call(path)
        assert all(w in str(e.value) for w in words), str(e.value)
    assert os.listdir(tmp_path) == []


def test_a_plot_must_be_a_png_checked_before_drawing(tmp_path, small_spectrum):
    for name in ("figure.pdf", "figure"):
        with pytest.raises(ValueError) as e:
            small_spectrum.plot(tmp_path / name)
        assert "allowed: a .png file" in str(e.value) and "\n" not in str(e.value)
    assert os.listdir(tmp_path) == []


def test_an_output_directory_is_checked(tmp_path):
    f = tmp_path / "a-file"
    f.write_text("x")
    with pytest.raises(ValueError, match="not a directory"):
        check_output_dir("out", f)
    with pytest.raises(ValueError, match="does not exist"):
        check_output_dir("out", tmp_path / "a" / "b")
    assert check_output_dir("out", tmp_path / "new") == str(tmp_path / "new")
    assert os.listdir(tmp_path) == ["a-file"]


def test_the_canopy_command_refuses_bad_outputs_before_work(tmp_path):
    pytest.importorskip("prosail")
    (tmp_path / "d").mkdir()
    for extra, needle in (
        (["--out", "d"], "--out"),
        (["--plot", "p.txt"], ".png"),
        (["--out", "c.png", "--plot", "c.png"], "the same file"),
        (["--out", "no/c.csv"], "does not exist"),
    ):
        r = subprocess.run(
            [sys.executable, "-m", "phyllo.canopy", "--preset", "soybean-1997"]
            + ["--lai", "3", *extra],
            capture_output=True,
            text=True,
            cwd=tmp_path,
            check=False,
            timeout=60,
        )
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and needle in lines[0], r.stderr
        assert sorted(os.listdir(tmp_path)) == ["d"]


def test_a_bdf_table_of_another_leaf_is_refused(tmp_path):
    leaf = phyllo.Leaf.preset("soybean-1997")
    table = phyllo.Bsdf(
        leaf, wavelengths_nm=[550.0], incidence_deg=[0.0, 45.0], patches="4x8",
        rays=500,
    ).table  # fmt: skip
    export = pytest.importorskip("phyllo.export")
    export.write_bdf_npz(tmp_path / "t.npz", table)
    back = export.read_bdf_npz(tmp_path / "t.npz")
    assert back.leaf == leaf.to_dict()
    wi = np.array([[0.0, 0.0, 1.0]])
    b = phyllo.Bsdf.from_table(leaf, back)
    assert b.eval(wi, wi, [550.0]).shape == (1, 1)
    other = leaf.replace(chlorophyll_ug_cm2=20.0)
    with pytest.raises(ValueError) as e:
        phyllo.Bsdf.from_table(other, back)
    msg = str(e.value)
    assert "\n" not in msg and "another leaf" in msg and "chlorophyll_ug_cm2" in msg
