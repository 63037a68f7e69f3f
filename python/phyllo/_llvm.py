"""Whether Mitsuba's ``llvm_ad_spectral`` variant can render here, found by rendering.

Dr.Jit's LLVM backend loads the libLLVM that ``DRJIT_LIBLLVM_PATH`` names, else the
first one it finds. An old one can load and still fail: with Debian 12's libLLVM-15,
``dr.has_backend(dr.JitBackend.LLVM)`` is true, but the first kernel that uses a
NaN-propagating minimum or maximum stops the whole process with ``LLVM ERROR: Cannot
select: ... fmaximum`` (SIGABRT). So :func:`probe` renders a 4 x 4 scene in
``llvm_ad_spectral`` in a subprocess (an abort there cannot kill the caller), with
the caller's interpreter and the ``DRJIT_LIBLLVM_PATH`` the caller would use
(:func:`libllvm_path`), an empty kernel cache (``DRJIT_CACHE_DIR``, so that this
libLLVM compiles every kernel, whatever the cache holds) and a timeout. The verdict
is kept per process and per value of ``DRJIT_LIBLLVM_PATH``; it takes about a second.

This module needs neither Mitsuba nor phyllo's compiled core in the calling process.
``python -m phyllo._llvm`` prints the verdict in one line (exit status 0 where the
variant renders, 1 where it does not, 2 where Mitsuba or the variant is missing;
``--quiet`` prints nothing); ``scripts/setup.sh`` uses it to decide whether to install
Debian's ``libllvm19``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

__all__ = [
    "DEBIAN_LIBLLVM",
    "VARIANT",
    "Verdict",
    "libllvm_path",
    "probe",
    "quiet_llvm_loader",
    "use_default_libllvm",
]

#: Debian's libllvm19, which Dr.Jit's LLVM backend renders with.
DEBIAN_LIBLLVM = "/usr/lib/x86_64-linux-gnu/libLLVM-19.so"
#: The variant the probe renders in.
VARIANT = "llvm_ad_spectral"
#: Seconds the probe may take (it takes about one; a busy machine may take more).
TIMEOUT_S = 90.0
#: What to do about it, for messages.
REMEDY = (
    "install Debian's libllvm19 (scripts/setup.sh does, as root) or point "
    "DRJIT_LIBLLVM_PATH at a newer libLLVM"
)

# The probe itself: run as `python -c` with the caller's interpreter, so that it needs
# only mitsuba. It prints one JSON object per line on stdout: what it loaded, then
# {"ok": true} or {"error": ...}. An abort in LLVM ends it without the last line.
_CHILD = r"""
import json, sys
if sys.path and sys.path[0] == "":
    del sys.path[0]  # a mitsuba.py in the working directory must not shadow Mitsuba

def say(**fields):
    print(json.dumps(fields), flush=True)

try:
    import drjit as dr
    import mitsuba as mi
except ImportError as e:
    say(error=f"mitsuba cannot be imported ({str(e).splitlines()[0]})", mitsuba=True)
    sys.exit(0)
if "llvm_ad_spectral" not in mi.variants():
    say(error="this mitsuba has no llvm_ad_spectral variant", mitsuba=True)
    sys.exit(0)
if not dr.has_backend(dr.JitBackend.LLVM):
    say(error="Dr.Jit cannot load libLLVM")
    sys.exit(0)
loaded = None
try:
    with open("/proc/self/maps") as maps:
        loaded = next((l.split()[-1] for l in maps if "libLLVM" in l), None)
except OSError:
    pass
say(loaded=loaded, version=".".join(map(str, dr.detail.llvm_version())))
mi.set_variant("llvm_ad_spectral")
# as phyllo.mitsuba.register() sets them for the phyllo_leaf plugin
dr.set_flag(dr.JitFlag.SymbolicLoops, False)
dr.set_flag(dr.JitFlag.SymbolicCalls, False)
t = mi.ScalarTransform4f()
scene = mi.load_dict({
    "type": "scene",
    "integrator": {"type": "path", "max_depth": 3},
    "sensor": {
        "type": "perspective",
        "fov": 40.0,
        "to_world": t.look_at(origin=[0, -1, 1], target=[0, 0, 0], up=[0, 0, 1]),
        "film": {"type": "hdrfilm", "width": 4, "height": 4,
                 "rfilter": {"type": "gaussian"}},
        "sampler": {"type": "independent", "sample_count": 2},
    },
    "plate": {"type": "rectangle", "bsdf": {"type": "diffuse"}},
    "sun": {"type": "directional", "direction": [0.0, 0.5, -0.8],
            "irradiance": {"type": "d65"}},
    "sky": {"type": "constant",
            "radiance": {"type": "rgb", "value": [0.2, 0.3, 0.5]}},
})
pixels = mi.TensorXf(mi.render(scene, seed=1)).numpy()
if not (pixels.size == 48 and (pixels == pixels).all() and pixels.mean() > 0):
    say(error="the test render gave no finite, lit picture")
else:
    say(ok=True)
"""

# Dr.Jit's own complaints while it looks for libLLVM (printed at `import drjit`).
_LOADER_LINES = re.compile(r"^(jit_find_library|jitc?_llvm_init)\(\): ")


@dataclass(frozen=True)
class Verdict:
    """What :func:`probe` found."""

    #: Whether a render in ``llvm_ad_spectral`` worked.
    usable: bool
    #: Why not, in one line (empty where usable).
    reason: str
    #: The ``DRJIT_LIBLLVM_PATH`` it ran with (None: unset, Dr.Jit searched).
    libllvm_path: str | None
    #: The libLLVM file Dr.Jit loaded, and its version, where it loaded one.
    loaded: str | None
    version: str | None
    #: How long the probe took.
    seconds: float
    #: Whether Mitsuba itself is missing or lacks the variant (another libLLVM
    #: would not help).
    no_mitsuba: bool = False

    def describe(self) -> str:
        """One line: the verdict and why."""
        if self.usable:
            return (
                f"{VARIANT} renders here (libLLVM {self.version}, {self.loaded}; "
                f"probe {self.seconds:.1f} s)"
            )
        return f"{VARIANT} cannot render here: {self.reason}"


_verdicts: dict[str | None, Verdict] = {}


def libllvm_path() -> str | None:
    """The ``DRJIT_LIBLLVM_PATH`` that ``phyllo.mitsuba`` gives Dr.Jit: the
    variable where set, else Debian's libLLVM-19.so where installed, else None."""
    if "DRJIT_LIBLLVM_PATH" in os.environ:
        return os.environ["DRJIT_LIBLLVM_PATH"]
    return DEBIAN_LIBLLVM if os.path.exists(DEBIAN_LIBLLVM) else None


def use_default_libllvm() -> None:
    """Point ``DRJIT_LIBLLVM_PATH`` at Debian's libLLVM-19.so where the variable is
    unset and the file exists. Dr.Jit reads the variable when it is imported."""
    path = libllvm_path()
    if path is not None:
        os.environ.setdefault("DRJIT_LIBLLVM_PATH", path)


def probe(timeout_s: float = TIMEOUT_S) -> Verdict:
    """Whether ``llvm_ad_spectral`` renders with the libLLVM that Dr.Jit would load
    in this process (see the module docstring); the first call per value of
    ``DRJIT_LIBLLVM_PATH`` runs the subprocess, later ones return its verdict."""
    path = libllvm_path()
    if path not in _verdicts:
        _verdicts[path] = _run(path, timeout_s)
    return _verdicts[path]


def _run(path: str | None, timeout_s: float) -> Verdict:
    env = dict(os.environ)
    env.pop("DRJIT_LIBLLVM_PATH", None)
    if path is not None:
        env["DRJIT_LIBLLVM_PATH"] = path
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="phyllo-llvm-probe-") as cache:
        env["DRJIT_CACHE_DIR"] = cache
        try:
            r = subprocess.run(
                [sys.executable, "-c", _CHILD],
                env=env,
                stdin=subprocess.DEVNULL,
                capture_output=True,
                text=True,
                errors="replace",
                timeout=timeout_s,
                check=False,
            )
        except subprocess.TimeoutExpired:
            seconds = time.perf_counter() - start
            return Verdict(
                False,
                f"the test render did not finish in {timeout_s:g} s",
                path,
                None,
                None,
                seconds,
            )
        except OSError as e:
            seconds = time.perf_counter() - start
            reason = f"cannot run {sys.executable} ({e})"
            return Verdict(False, reason, path, None, None, seconds)
    seconds = time.perf_counter() - start
    said: dict[str, object] = {}
    for line in r.stdout.splitlines():
        with contextlib.suppress(ValueError):
            fields = json.loads(line)
            if isinstance(fields, dict):
                said.update(fields)
    loaded = said.get("loaded")
    version = said.get("version")
    loaded = str(loaded) if loaded is not None else None
    version = str(version) if version is not None else None
    if said.get("ok") is True and r.returncode == 0:
        return Verdict(True, "", path, loaded, version, seconds)
    reason = _reason(r, said, path, loaded, version)
    no_mitsuba = said.get("mitsuba") is True
    return Verdict(False, reason, path, loaded, version, seconds, no_mitsuba)


def _reason(
    r: subprocess.CompletedProcess,
    said: dict[str, object],
    path: str | None,
    loaded: str | None,
    version: str | None,
) -> str:
    """Why the probe failed, in one line."""
    err = [line.strip() for line in r.stderr.splitlines() if line.strip()]
    llvm_error = next((line for line in err if line.startswith("LLVM ERROR")), None)
    if llvm_error is not None:
        # drop LLVM's node addresses and operands: "LLVM ERROR: Cannot select: f32 =
        # fmaximum"
        short = re.sub(r"\s*0x[0-9a-fA-F]+:?", "", llvm_error).split(",")[0]
        lib = f"libLLVM {version} ({loaded or path or 'found by Dr.Jit'})"
        return (
            f"{lib} cannot compile Dr.Jit's kernels, the test render aborted: {short}"
        )
    if "error" in said:
        detail = next(
            (_LOADER_LINES.sub("", line) for line in err if _LOADER_LINES.match(line)),
            None,
        )
        where = f"DRJIT_LIBLLVM_PATH={path}" if path is not None else "no libLLVM"
        text = f"{said['error']} ({where}"
        return f"{text}: {detail})" if detail else f"{text})"
    if r.returncode < 0:
        how = f"was killed by signal {-r.returncode}"
    else:
        how = f"exited with status {r.returncode}"
    last = err[-1] if err else "no message"
    return f"the test render {how} ({last})"


@contextlib.contextmanager
def quiet_llvm_loader() -> Iterator[None]:
    """Hold back Dr.Jit's messages about loading libLLVM (``jit_find_library()``,
    ``jitc_llvm_init()``, printed on file descriptor 2 when it is imported) and pass
    every other line through: for callers that import Mitsuba to render without
    LLVM, when :func:`probe` has already said why LLVM is out."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):
        yield
        return
    with tempfile.TemporaryFile(mode="w+b") as held:
        os.dup2(held.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            held.seek(0)
            text = held.read().decode(errors="replace")
            rest = [
                line
                for line in text.splitlines(keepends=True)
                if not _LOADER_LINES.match(line)
            ]
            if rest:
                sys.stderr.write("".join(rest))
                sys.stderr.flush()


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m phyllo._llvm``: the verdict in one line; exit status 0 where the
    variant renders, 2 where Mitsuba or its LLVM variant is missing, else 1."""
    p = argparse.ArgumentParser(
        prog="python -m phyllo._llvm",
        description=f"Whether Mitsuba's {VARIANT} variant renders here (a 4x4 test "
        "render in a subprocess, with this DRJIT_LIBLLVM_PATH).",
    )
    p.add_argument("--quiet", action="store_true", help="print nothing")
    p.add_argument(
        "--timeout",
        type=float,
        default=TIMEOUT_S,
        metavar="S",
        help=f"seconds the test render may take (default {TIMEOUT_S:g})",
    )
    args = p.parse_args(argv)
    verdict = probe(timeout_s=args.timeout)
    if not args.quiet:
        print(verdict.describe())
    if verdict.usable:
        return 0
    return 2 if verdict.no_mitsuba else 1


if __name__ == "__main__":
    sys.exit(main())
