"""The leaf as a Mitsuba 3 BSDF: the plugin ``phyllo_leaf`` (spectral variants).

>>> import mitsuba as mi
>>> import phyllo.mitsuba
>>> mi.set_variant("llvm_ad_spectral")          # or "scalar_spectral"
>>> phyllo.mitsuba.register()
>>> bsdf = mi.load_dict({"type": "phyllo_leaf", "preset": "soybean-1997"})

Parameters of ``phyllo_leaf``:

============ ======= ======= ===========================================================
parameter    type    default meaning
============ ======= ======= ===========================================================
``preset``   string  -       a phyllo preset (``phyllo presets``), or
``leaf``     string  -       the path of a leaf file (TOML, or a reference JSON sample
                             file with ``model``); exactly one of the two
``model``    string  -       with ``leaf``: ``"abmb"`` or ``"abmu"`` for a JSON file
``seed``     integer 0       seed of the BSDF table and of the walks
``roulette`` boolean true    Russian roulette in the walks (unbiased either way)
============ ======= ======= ===========================================================

Frame. The leaf is two-sided: its adaxial side (the face) lies along the shading
normal ``si.sh_frame.n``, so a local direction with ``z > 0`` is on the adaxial side
and one with ``z < 0`` on the abaxial side (the back). It reflects and transmits on
both sides (flags: diffuse and glossy reflection and transmission, front and back).

Sampling and evaluation. ``sample()`` runs the model's own random walk
(:meth:`phyllo.Bsdf.sample`: one walk per lane, spectral path reuse over the lane's
wavelengths); the walk of each lane is keyed by the float bits of the sampler's
``sample1``/``sample2`` values, so a render with a fixed sampler seed is reproducible.
``eval()`` and ``pdf()`` read the smoothed goniophotometer table
(:meth:`phyllo.Bsdf.eval`, :meth:`phyllo.Bsdf.pdf`; built once per leaf and seed, a
few seconds, on first use) for multiple importance sampling; ``eval()`` returns
``f * |cos theta_o|`` as Mitsuba expects. The pdf is floored at ``1e-4`` 1/sr (the
same in ``sample()`` and ``pdf()``) so that a walk's rare exit into an empty table bin
is not dropped by MIS. Mitsuba's ``si.wi`` (toward the camera in radiance transport)
is passed as phyllo's ``wi``: this relies on the reciprocity of the leaf between two
half-spaces of air, ``f(wi, wo) = f(wo, wi)``. A sample is reported as glossy
reflection (component 0) or glossy transmission (component 1), with ``eta = 1``; a
context that disables one component gets weight 0 for that component's samples
(unbiased for the other) and no value from ``eval()``.

Wavelengths. Mitsuba samples wavelengths in 360-830 nm; phyllo's models have data in
:attr:`phyllo.Bsdf.wavelength_range_nm` only (400-700 nm for ``abm97``, the paper's
range). Wavelengths outside are clamped into that range (for ``abm97`` the leaf at
360-400 nm looks as at 400 nm, and at 700-830 nm as at 700 nm). RGB, monochrome and polarised variants are refused.

JIT variants (``llvm_ad_spectral``, ``cuda_ad_spectral``) call the plugin on whole
wavefronts, converted to numpy and back; :func:`register` therefore turns off
Dr.Jit's symbolic loops and calls (``dr.JitFlag.SymbolicLoops``,
``dr.JitFlag.SymbolicCalls``), which Mitsuba's integrators then run evaluated.
Mitsuba's LLVM backend needs a libLLVM it can load and compile with: if
``DRJIT_LIBLLVM_PATH`` is unset and Debian's ``libllvm19`` is installed, importing this
module points the variable at ``/usr/lib/x86_64-linux-gnu/libLLVM-19.so``. An older
libLLVM may load and then abort the process at the first render (Debian 12's
libLLVM-15 does), so :func:`llvm_available` decides by a test render in a subprocess
(:func:`phyllo._llvm.probe`).
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from phyllo import _llvm

_llvm.use_default_libllvm()  # before Dr.Jit is imported: it reads the variable then

try:
    import drjit as dr
    import mitsuba as mi
except ImportError:
    raise ImportError(
        "phyllo.mitsuba needs Mitsuba 3: pip install 'phyllo[mitsuba]'"
    ) from None

import phyllo
from phyllo._errors import bad_input

__all__ = ["PLUGIN", "SPECTRAL_VARIANTS", "llvm_available", "register"]

#: The name of the BSDF type that :func:`register` adds.
PLUGIN = "phyllo_leaf"
#: The Mitsuba variants the plugin works in (those of them compiled into mitsuba).
SPECTRAL_VARIANTS = ("scalar_spectral", "llvm_ad_spectral", "cuda_ad_spectral")

#: Floor of the table's pdf, 1/sr (see the module docstring).
_PDF_FLOOR_PER_SR = 1e-4
#: Below this many lanes a call runs the walks on the calling thread.
_SERIAL_LANES = 256
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)

_F = mi.BSDFFlags
_REFLECTION = _F.DiffuseReflection | _F.GlossyReflection
_TRANSMISSION = _F.DiffuseTransmission | _F.GlossyTransmission
_SIDES = _F.FrontSide | _F.BackSide

_bsdfs: dict[tuple[str, int], phyllo.Bsdf] = {}
_classes: dict[str, type] = {}


def llvm_available() -> bool:
    """Whether ``llvm_ad_spectral`` renders here: a 4 x 4 test render in a subprocess
    with this process's ``DRJIT_LIBLLVM_PATH`` (:func:`phyllo._llvm.probe`, about a
    second the first time, then remembered). Dr.Jit's having an LLVM backend is not
    enough: an old libLLVM loads and then aborts the process at the first render."""
    return bool(dr.has_backend(dr.JitBackend.LLVM)) and _llvm.probe().usable


def register() -> None:
    """Register the BSDF type ``phyllo_leaf`` in the current Mitsuba variant.

    Call it after ``mi.set_variant`` (and again after switching variants). Raises
    ``ValueError`` unless the variant is an unpolarised spectral one. In JIT variants
    it turns off Dr.Jit's symbolic loops and calls (see the module docstring).
    """
    variant = mi.variant()
    if variant is None or not mi.is_spectral or mi.is_polarized:
        raise bad_input(
            f"invalid Mitsuba variant for {PLUGIN}: {variant!r} (allowed: an "
            f"unpolarised spectral variant, {', '.join(SPECTRAL_VARIANTS)}, set by "
            "mi.set_variant)"
        )
    if dr.is_jit_v(mi.Float):
        dr.set_flag(dr.JitFlag.SymbolicLoops, False)
        dr.set_flag(dr.JitFlag.SymbolicCalls, False)
    if variant not in _classes:
        _classes[variant] = _leaf_class()
    cls = _classes[variant]
    mi.register_bsdf(PLUGIN, lambda props: cls(props))


def _bsdf_for(leaf: phyllo.Leaf, seed: int) -> phyllo.Bsdf:
    """One :class:`phyllo.Bsdf` per leaf and seed in the process, so that scenes
    (and variants) sharing a leaf build its table once."""
    key = (json.dumps(leaf.to_dict(), sort_keys=True), seed)
    if key not in _bsdfs:
        _bsdfs[key] = phyllo.Bsdf(leaf, seed=seed)
    return _bsdfs[key]


def _leaf_from(props: Any) -> phyllo.Leaf:
    has_preset, has_leaf = "preset" in props, "leaf" in props
    if has_preset == has_leaf:
        raise bad_input(
            f"invalid {PLUGIN} parameters: {sorted(props.keys())} (allowed: exactly one "
            "of 'preset', a phyllo preset name, or 'leaf', the path of a leaf file)"
        )
    model = props.get("model") if "model" in props else None
    if has_preset:
        if model is not None:
            raise bad_input(
                f"invalid {PLUGIN} model: {model!r} (allowed: only with 'leaf')"
            )
        return phyllo.Leaf.preset(str(props.get("preset")))
    path = str(props.get("leaf"))
    if not os.path.isfile(path):
        raise bad_input(f"invalid {PLUGIN} leaf: {path!r} (allowed: a readable file)")
    return phyllo.Leaf.from_file(path, model=model)


def _splitmix64(x: np.ndarray) -> np.ndarray:
    """The SplitMix64 finaliser, lane by lane (uint64 arithmetic wraps)."""
    x = x + _GOLDEN
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


def _keys(sample1: Any, sample2: Any, n: int) -> np.ndarray:
    """A walk key per lane from the float bits of the sampler's three numbers."""
    u1 = np.broadcast_to(np.asarray(sample1, np.float32).reshape(-1), (n,))
    u2 = np.asarray(sample2, np.float32).reshape(2, -1)
    bits = [np.ascontiguousarray(np.broadcast_to(u, (n,))).view(np.uint32) for u in u2]
    b1 = np.ascontiguousarray(u1).view(np.uint32).astype(np.uint64)
    k = (b1 << np.uint64(32)) | bits[0].astype(np.uint64)
    return _splitmix64(_splitmix64(k) ^ bits[1].astype(np.uint64))


def _lanes(x: Any, rows: int) -> np.ndarray:
    """A Mitsuba vector or spectrum (scalar or wide) as a (lanes, rows) float64 array."""
    return np.asarray(x, dtype=np.float64).reshape(rows, -1).T


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalised directions and where they are usable (finite, not degenerate)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        norm = np.linalg.norm(v, axis=1)
        ok = np.isfinite(norm) & (norm > 0.5)
        u = np.where(ok[:, None], v / np.where(ok, norm, 1.0)[:, None], 0.0)
    return u, ok


def _leaf_class() -> type:
    """The plugin class for the current variant (``mi.BSDF`` is per variant)."""
    jit = dr.is_jit_v(mi.Float)
    n_wavelengths = len(mi.UnpolarizedSpectrum(0.0))

    def to_float(a: np.ndarray) -> Any:
        if jit:
            return mi.Float(np.ascontiguousarray(a, dtype=np.float32))
        return float(a[0])

    def to_uint(a: np.ndarray) -> Any:
        if jit:
            return mi.UInt32(np.ascontiguousarray(a, dtype=np.uint32))
        return int(a[0])

    def to_vector(a: np.ndarray) -> Any:
        return mi.Vector3f(*(to_float(a[:, j]) for j in range(3)))

    def to_spectrum(a: np.ndarray) -> Any:
        return mi.UnpolarizedSpectrum(*(to_float(a[:, j]) for j in range(a.shape[1])))

    class PhylloLeaf(mi.BSDF):
        """``phyllo_leaf``: see the docstring of :mod:`phyllo.mitsuba`."""

        def __init__(self, props: Any) -> None:
            mi.BSDF.__init__(self, props)
            seed = props.get("seed", 0)
            if (
                not isinstance(seed, int)
                or isinstance(seed, bool)
                or not (0 <= seed < 2**64)
            ):
                raise bad_input(
                    f"invalid {PLUGIN} seed: {seed!r} (allowed: an integer in [0, 2^64))"
                )
            roulette = props.get("roulette", True)
            if not isinstance(roulette, bool):
                raise bad_input(
                    f"invalid {PLUGIN} roulette: {roulette!r} (allowed: true or false)"
                )
            self.leaf = _leaf_from(props)
            self.seed = seed
            self.roulette = roulette
            self.bsdf = _bsdf_for(self.leaf, seed)
            self.wavelength_range_nm = tuple(self.bsdf.wavelength_range_nm)
            reflection = _REFLECTION | _SIDES
            transmission = _TRANSMISSION | _SIDES
            self.m_components = [reflection, transmission]
            self.m_flags = reflection | transmission

        # -- numpy side ---------------------------------------------------------

        def _inputs(self, si: Any, active: Any, *more: Any) -> dict[str, np.ndarray]:
            """The lanes of a call: unit ``wi`` (invalid lanes get +z), the clamped
            wavelengths and the mask of lanes to compute; ``more`` are widened too."""
            if dr.flag(dr.JitFlag.SymbolicScope):
                raise RuntimeError(
                    f"{PLUGIN} cannot run in a symbolic loop or call: call "
                    "phyllo.mitsuba.register() (it turns Dr.Jit's symbolic loops and "
                    "calls off) and keep dr.JitFlag.SymbolicLoops/SymbolicCalls off"
                )
            wi = _lanes(si.wi, 3)
            wl = _lanes(si.wavelengths, n_wavelengths)
            act = np.asarray(active, dtype=bool).reshape(-1)
            arrays = [wi, wl, act, *more]
            n = max(len(a) for a in arrays)
            wi, wl, act, *rest = (np.broadcast_to(a, (n, *a.shape[1:])) for a in arrays)
            wi, ok = _unit(wi)
            ok &= act & (np.abs(wi[:, 2]) > 1e-7)
            wi = np.where(ok[:, None], wi, (0.0, 0.0, 1.0))
            lo, hi = self.wavelength_range_nm
            wl = np.clip(np.nan_to_num(wl, nan=lo), lo, hi)
            return {"n": n, "wi": wi, "wl": wl, "ok": ok, "rest": rest}

        def _threads(self, n: int) -> int | None:
            return 1 if n < _SERIAL_LANES else None

        def _pdf(self, wi: np.ndarray, wo: np.ndarray, ok: np.ndarray) -> np.ndarray:
            pdf = self.bsdf.pdf(wi, wo)
            return np.where(ok, np.maximum(pdf, _PDF_FLOOR_PER_SR), 0.0)

        def _enabled(self, ctx: Any, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
            """Lanes whose event (reflection or transmission) the context allows."""
            reflect = ctx.is_enabled(_F.GlossyReflection, 0)
            transmit = ctx.is_enabled(_F.GlossyTransmission, 1)
            is_reflection = wi[:, 2] * wo[:, 2] > 0
            return np.where(is_reflection, reflect, transmit)

        def _eval_pdf(
            self, ctx: Any, si: Any, wo: Any, active: Any
        ) -> tuple[np.ndarray, np.ndarray]:
            lanes = self._inputs(si, active, _lanes(wo, 3))
            wi, wl, ok = lanes["wi"], lanes["wl"], lanes["ok"]
            wo_np, ok_wo = _unit(lanes["rest"][0])
            ok = ok & ok_wo
            wo_np = np.where(ok[:, None], wo_np, wi)
            f = self.bsdf.eval(wi, wo_np, wl) * np.abs(wo_np[:, 2:3])
            value = np.where((ok & self._enabled(ctx, wi, wo_np))[:, None], f, 0.0)
            return value, self._pdf(wi, wo_np, ok)

        # -- Mitsuba's interface ------------------------------------------------

        def sample(
            self, ctx: Any, si: Any, sample1: Any, sample2: Any, active: Any = True
        ) -> tuple[Any, Any]:
            lanes = self._inputs(si, active)
            n, wi, wl, ok = lanes["n"], lanes["wi"], lanes["wl"], lanes["ok"]
            s = self.bsdf.sample(
                wi,
                wl,
                seed=self.seed,
                keys=_keys(sample1, sample2, n),
                roulette=self.roulette,
                threads=self._threads(n),
            )
            wo = np.asarray(s.wo, dtype=np.float64)
            ok = ok & ~np.asarray(s.absorbed, dtype=bool)
            wo = np.where(ok[:, None], wo, wi)
            ok &= self._enabled(ctx, wi, wo)
            weight = np.where(ok[:, None], s.weight, 0.0)
            transmitted = np.asarray(s.is_transmission, dtype=bool)
            pdf = self._pdf(wi, wo, ok)

            bs = dr.zeros(mi.BSDFSample3f, n) if jit else mi.BSDFSample3f()
            bs.wo = to_vector(wo)
            bs.pdf = to_float(pdf)
            bs.eta = 1.0
            bs.sampled_type = to_uint(
                np.where(
                    transmitted, int(_F.GlossyTransmission), int(_F.GlossyReflection)
                )
            )
            bs.sampled_component = to_uint(transmitted.astype(np.uint32))
            return bs, to_spectrum(weight)

        def eval(self, ctx: Any, si: Any, wo: Any, active: Any = True) -> Any:
            value, _ = self._eval_pdf(ctx, si, wo, active)
            return to_spectrum(value)

        def pdf(self, ctx: Any, si: Any, wo: Any, active: Any = True) -> Any:
            lanes = self._inputs(si, active, _lanes(wo, 3))
            wi, ok = lanes["wi"], lanes["ok"]
            wo_np, ok_wo = _unit(lanes["rest"][0])
            ok = ok & ok_wo
            return to_float(self._pdf(wi, np.where(ok[:, None], wo_np, wi), ok))

        def eval_pdf(
            self, ctx: Any, si: Any, wo: Any, active: Any = True
        ) -> tuple[Any, Any]:
            value, pdf = self._eval_pdf(ctx, si, wo, active)
            return to_spectrum(value), to_float(pdf)

        def to_string(self) -> str:
            return (
                f"PhylloLeaf[leaf={self.leaf.to_dict()}, seed={self.seed}, "
                f"roulette={self.roulette}]"
            )

    return PhylloLeaf
