"""Private helpers of the phyllo package, below every other module of it.

- read-only arrays (:func:`frozen`) and the checks of JSON data read back
  (:func:`json_object`, :func:`checked`, :func:`key`, :func:`numbers`);
- the text of numbers as the core's writers put them in every CSV
  (:func:`number_texts`, :func:`csv_table`);
- the one writer of output files (:class:`OutputFile`), with the rules of the
  command line's (crates/phyllo-cli/src/output.rs): a regular file (or a new path)
  is written atomically, through a temporary file in its directory and a rename,
  keeping an existing file's permissions (a new file gets 0644); a symbolic link is
  followed, so its target is replaced and the link stays; anything else that exists
  (a device, a named pipe) is written in place, never replaced. Paths are checked
  before any work, with one-line ``ValueError``;
- figures off-screen or through pyplot, and their PNG bytes (matplotlib, an optional
  dependency, imported when drawing);
- each model's default leaf (:func:`model_preset`: the first of its presets in the
  core's list);
- what the package's command lines share: the leaf of ``--preset``/``--leaf``
  (:func:`load_leaf`), one-line argument errors (:class:`ArgumentParser`), and
  SIGINT and SIGTERM stopping them with one line, exit status 130 or 143 and
  nothing written (:func:`run_command`).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import re
import signal
import stat
import sys
import tempfile
import threading
from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from phyllo import _phyllo
from phyllo._errors import bad_input

if TYPE_CHECKING:
    from matplotlib.figure import Figure

# --- arrays and JSON data ---------------------------------------------------------


def frozen(
    values: Any,
    dtype: Any = np.float64,
    *,
    name: str | None = None,
    ndim: int | None = None,
) -> np.ndarray:
    """``values`` as a new read-only array of ``dtype``; with ``ndim``, a
    ``ValueError`` naming ``name`` for another number of dimensions."""
    a = np.array(values, dtype=dtype)
    if ndim is not None and a.ndim != ndim:
        raise bad_input(
            f"invalid {name}: an array of shape {a.shape} (allowed: {ndim}-D)"
        )
    a.flags.writeable = False
    return a


def checked(value: Any, kind: type | tuple[type, ...], what: str, allowed: str) -> Any:
    """``value`` if it is a ``kind``, else a ``ValueError`` (bad data, not a bad call)."""
    if not isinstance(value, kind):
        raise bad_input(f"invalid {what}: {type(value).__name__} (allowed: {allowed})")
    return value


def key(obj: Mapping[str, Any], name: str, where: str) -> Any:
    """``obj[name]``, or a ``ValueError`` saying that ``where`` lacks it."""
    if name not in obj:
        raise bad_input(f"invalid {where}: missing key {name!r}")
    return obj[name]


def numbers(values: Any, what: str) -> list[float]:
    """A JSON list of numbers; ``null`` is NaN (the core writes NaN as ``null``)."""
    values = checked(values, list, what, "a list of numbers")
    try:
        return [math.nan if v is None else float(v) for v in values]
    except (TypeError, ValueError):
        raise bad_input(f"invalid {what}: not a list of numbers") from None


def json_object(obj: Mapping[str, Any] | str, what: str) -> Mapping[str, Any]:
    """A JSON object, given as one or as its text; ``ValueError`` if it is not."""
    if isinstance(obj, str):
        try:
            obj = json.loads(obj)
        except json.JSONDecodeError as e:
            raise bad_input(f"not JSON: {e}") from None
    return checked(obj, Mapping, what, "a JSON object")


def number_texts(values: Any) -> list[str]:
    """Each number as the core's CSV writers write it (the shortest text that reads
    back exactly, never in exponent form, ``NaN``, ``inf``), by the extension's
    :func:`phyllo._phyllo.format_numbers`."""
    v = np.ascontiguousarray(values, dtype=np.float64).ravel()
    if v.size == 0:
        return []
    return _phyllo.format_numbers(v)


def csv_table(columns: Mapping[str, Any]) -> str:
    """A CSV with a header of the keys and one row per index of the columns: numbers
    as :func:`number_texts` writes them, strings as they are."""
    cells = []
    for column in columns.values():
        if isinstance(column, (tuple, list)) and all(
            isinstance(c, str) for c in column
        ):
            cells.append(list(column))
        else:
            cells.append(number_texts(column))
    rows = [",".join(columns), *(",".join(row) for row in zip(*cells))]
    return "\n".join(rows) + "\n"


def _reason(e: OSError) -> str:
    return e.strerror or str(e) or type(e).__name__


def wavelength_span(w: Any) -> str:
    """Wavelengths in words for a message: a few listed, or their count and range."""
    w = np.asarray(w, dtype=np.float64)
    if len(w) == 0:
        return "no wavelengths"
    if len(w) <= 6:
        return ", ".join(f"{x:g}" for x in w) + " nm"
    return f"{len(w)} wavelengths, {w.min():g}-{w.max():g} nm"


# --- output files -----------------------------------------------------------------


def _parent(path: str) -> str:
    return os.path.dirname(path) or "."


class OutputFile:
    """An output path, checked before any work: what it names once symbolic links
    are followed, and whether that is a special file written in place.

    ``OutputFile(field, path, suffix=".png")`` raises one-line ``ValueError``
    (naming ``field``) for a directory, a missing directory, a file that cannot be
    created there, or (for a new or regular file) another suffix than ``suffix``.
    """

    def __init__(
        self, field: str, path: str | os.PathLike[str], suffix: str | None = None
    ) -> None:
        self.shown = os.fspath(path)
        self.target = os.path.realpath(self.shown)

        def bad(why: str) -> ValueError:
            return bad_input(f"invalid {field}: {self.shown} ({why})")

        try:
            st = os.stat(self.target)
        except OSError:
            st = None
        if st is not None and stat.S_ISDIR(st.st_mode):
            raise bad("a directory; allowed: a file path")
        self.special = st is not None and not stat.S_ISREG(st.st_mode)
        if self.special:
            if not os.access(self.target, os.W_OK):
                raise bad("not writable")
            return
        if suffix is not None and not self.target.lower().endswith(suffix.lower()):
            raise bad(f"allowed: a {suffix} file")
        directory = _parent(self.target)
        if not os.path.isdir(directory):
            raise bad(f"directory {_parent(self.shown)} does not exist")
        try:
            with tempfile.NamedTemporaryFile(prefix=".phyllo-check-", dir=directory):
                pass
        except OSError as e:
            raise bad(f"cannot create a file in {directory}: {_reason(e)}") from None

    def write(self, data: bytes) -> None:
        """Write ``data``: atomically for a regular file, in place for a special one.
        A signal caught by :func:`run_command` before the rename stops it (nothing
        written)."""
        if self.special:
            fd = os.open(self.target, os.O_WRONLY)
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            return
        tmp = _temporary(self, data)
        try:
            check_stop()
            os.replace(tmp, self.target)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise


def _temporary(out: OutputFile, data: bytes) -> str:
    """A temporary file beside ``out``'s target holding ``data``, with the mode the
    result is to have: the old file's, or 0644 (a temporary file is private)."""
    fd, tmp = tempfile.mkstemp(prefix=".phyllo-", dir=_parent(out.target))
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        try:
            mode = os.stat(out.target).st_mode & 0o7777
        except OSError:
            mode = 0o644
        os.chmod(tmp, mode)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return tmp


def write_file(
    path: str | os.PathLike[str],
    data: bytes,
    *,
    field: str = "path",
    suffix: str | None = None,
) -> None:
    """Check ``path`` (:class:`OutputFile`) and write ``data`` there."""
    OutputFile(field, path, suffix).write(data)


def write_files(files: Iterable[tuple[OutputFile, bytes]]) -> None:
    """Write several checked files: every regular file's bytes go to a temporary
    file first, and the renames follow only when all are written (a failure or a
    signal before then leaves nothing); special files are written in place last."""
    files = list(files)
    pending: list[tuple[str, OutputFile]] = []
    try:
        for out, data in files:
            if not out.special:
                pending.append((_temporary(out, data), out))
        check_stop()
        for tmp, out in pending:
            os.replace(tmp, out.target)
        pending.clear()
    except BaseException:
        for tmp, _ in pending:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        raise
    for out, data in files:
        if out.special:
            out.write(data)


def check_output_dir(field: str, path: str | os.PathLike[str]) -> str:
    """A directory a function writes several files into: an existing one, or a new
    one (created when written) in an existing directory; one-line ``ValueError``
    naming ``field`` otherwise."""
    d = os.fspath(path)
    if os.path.exists(d) and not os.path.isdir(d):
        raise bad_input(
            f"invalid {field}: {d} (not a directory; allowed: a directory, created "
            "if missing)"
        )
    parent = _parent(os.path.abspath(d))
    if not os.path.isdir(d) and not os.path.isdir(parent):
        raise bad_input(f"invalid {field}: {d} (directory {parent} does not exist)")
    probe = d if os.path.isdir(d) else parent
    try:
        with tempfile.NamedTemporaryFile(prefix=".phyllo-check-", dir=probe):
            pass
    except OSError as e:
        raise bad_input(
            f"invalid {field}: {d} (cannot create files there: {_reason(e)})"
        ) from None
    return d


# --- figures ----------------------------------------------------------------------

#: Half-width of the shaded bands of the figures, in standard errors (about 95%).
BAND_SE = 2.0


def need_matplotlib() -> None:
    """``ImportError`` saying how to install matplotlib, if it is missing."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise ImportError(
            "plotting needs matplotlib: pip install matplotlib "
            "(or pip install 'phyllo[plot]')"
        ) from None


def figure(
    offscreen: bool, nrows: int, ncols: int, size: tuple[float, float], **kw: Any
) -> tuple[Figure, Any]:
    """A figure and its axes: off-screen (Agg, leaving pyplot's state alone) when it
    goes to a file, else pyplot's."""
    need_matplotlib()
    if not offscreen:
        import matplotlib.pyplot as plt

        return plt.subplots(nrows, ncols, figsize=size, layout="constrained", **kw)
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    return fig, fig.subplots(nrows, ncols, **kw)


def png_bytes(fig: Figure) -> bytes:
    """The figure as a PNG, 150 dpi."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=150)
    return buf.getvalue()


def plot_file(path: str | os.PathLike[str] | None) -> OutputFile | None:
    """The checked PNG file of a plot function's ``path`` (``None`` for none)."""
    return None if path is None else OutputFile("path", path, ".png")


# --- command lines ----------------------------------------------------------------


def load_leaf(
    preset: str | None, path: str | os.PathLike[str] | None, model: str | None
) -> tuple[_phyllo.Leaf, str]:
    """The leaf of a command line's ``--preset NAME`` or ``--leaf FILE`` (TOML, or a
    reference JSON sample file with ``--model``), by the rules of ``phyllo
    spectrum``, and its default name (the preset's, or the file's stem); one-line
    ``ValueError`` naming the option or the file."""
    if preset is not None:
        if model is not None:
            raise bad_input(
                "invalid --model: it applies only to a reference JSON sample file "
                "given with --leaf (a preset has its model)"
            )
        return _phyllo.Leaf.preset(preset), preset
    shown = os.fspath(path)
    try:
        leaf = _phyllo.Leaf.from_file(shown, model=model)
    except OSError as e:
        raise bad_input(f"cannot read leaf file {shown}: {_reason(e)}") from None
    except ValueError as e:
        message = str(e)
        if message.startswith("invalid model:"):
            message = "invalid --model:" + message[len("invalid model:") :]
        raise bad_input(message) from None
    return leaf, os.path.splitext(os.path.basename(shown))[0]


class ArgumentParser(argparse.ArgumentParser):
    """argparse with the command line's one-line errors (``PROG: message``, exit
    2): an option's own message that names it (``invalid seed: -1 (allowed: ...)``)
    without argparse's ``argument --seed:`` before it."""

    def error(self, message: str) -> Any:
        m = re.match(r"argument (-*)([^:/ ]+)[^:]*: (.*)", message, re.DOTALL)
        if m and m.group(3).startswith(f"invalid {m.group(2)}"):
            message = m.group(3)
        self.exit(2, f"{self.prog}: {' '.join(message.split())}\n")


# --- signals ----------------------------------------------------------------------


class Stopped(KeyboardInterrupt):
    """SIGINT or SIGTERM, raised by the handlers of :func:`run_command`."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def status(self) -> int:
        """The conventional exit status: 128 + the signal's number."""
        return 128 + self.signum


_received: list[int] = []


def _on_signal(signum: int, frame: Any) -> None:
    _received.append(signum)
    raise Stopped(signum)


def _unraisable(hook: Callable[[Any], None]) -> Callable[[Any], None]:
    """An ``sys.unraisablehook`` that gives a :class:`Stopped` swallowed where Python
    ignores exceptions (a weakref callback inside an import, a ``__del__``) another
    chance: the signal is sent again a moment later, from another thread, so that
    its handler runs once this context is left."""

    def unraisable(u: Any) -> None:
        if isinstance(u.exc_value, Stopped):
            threading.Timer(0.01, os.kill, (os.getpid(), u.exc_value.signum)).start()
        else:
            hook(u)

    return unraisable


def check_stop() -> None:
    """Raise :class:`Stopped` if a signal was caught (its exception may have been
    swallowed by a library that called back into Python)."""
    if _received:
        raise Stopped(_received[0])


def option_message(message: str, options: Mapping[str, str]) -> str:
    """A Python function's one-line refusal in a command line's words: the parameter
    it names (``invalid incidence_deg: ...``, or two of them, ``invalid a, b: ...``)
    written as the option that sets it (``invalid --incidence: ...``) where
    ``options`` maps it to one."""
    message = " ".join(message.split())
    m = re.match(r"invalid ([a-z0-9_]+(?:, [a-z0-9_]+)?)(?=[ :]|$)", message)
    if m and m.group(1) in options:
        message = f"invalid {options[m.group(1)]}{message[m.end() :]}"
    return message


def run_command(
    prog: str,
    body: Callable[[], int],
    bad_input: Callable[[str], str] | None = None,
) -> int:
    """Run a command line's ``body`` and return its exit status: one line on stderr
    (``PROG: ...``) and 2 for bad input (``ValueError``, its message passed through
    ``bad_input`` where given), 1 for a failure to read, write or import
    (``OSError``, ``ImportError``); SIGINT or SIGTERM stop it with one line, nothing
    written and status 130 or 143, also when a library (Dr.Jit) wrapped the
    signal's exception in its own."""
    handlers = {
        s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)
    }
    hook = sys.unraisablehook
    sys.unraisablehook = _unraisable(hook)
    _received.clear()
    try:
        return body()
    except BaseException as e:
        stop = e if isinstance(e, Stopped) else None
        if stop is None and _received:
            stop = Stopped(_received[0])
        if stop is not None:
            print(f"{prog}: interrupted; nothing written", file=sys.stderr)
            return stop.status
        if isinstance(e, KeyboardInterrupt):
            print(f"{prog}: interrupted; nothing written", file=sys.stderr)
            return 130
        if isinstance(e, ValueError):
            message = " ".join(str(e).split())
            if bad_input is not None:
                message = bad_input(message)
            print(f"{prog}: {message}", file=sys.stderr)
            return 2
        if isinstance(e, (OSError, ImportError)):
            print(f"{prog}: {' '.join(str(e).split())}", file=sys.stderr)
            return 1
        raise
    finally:
        sys.unraisablehook = hook
        for s, h in handlers.items():
            signal.signal(s, h)


def model_preset(model: str) -> str:
    """The preset that stands for ``model`` where no leaf is given: the first of its
    presets in the core's list (``phyllo.presets()``); one-line ``ValueError`` naming
    the models for an unknown one."""
    for p in _phyllo.presets():
        if p["model"] == model:
            return str(p["name"])
    raise bad_input(f"invalid model: {model!r} (allowed: {', '.join(_phyllo.MODELS)})")


def table_destination(out: Any, other_output: bool) -> tuple[Any, bool]:
    """Where a command line's table goes, as the core's commands decide it
    (crates/phyllo-cli/src/output.rs): ``(the --out path to check, whether to print
    it)``. ``--out FILE`` writes FILE, ``--out -`` prints, and without ``--out`` it
    is printed unless another output (``--plot``, ``--out-leaf``) was asked for."""
    if out is not None and str(out) == "-":
        return None, True
    if out is not None:
        return out, False
    return None, not other_output
