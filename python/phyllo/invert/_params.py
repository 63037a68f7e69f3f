"""The parameters an inversion fits, per model, and how they make a leaf.

For ``abmb`` and ``abmu`` the fit works in per-area contents, PROSPECT's units, not
in the leaf file's concentrations: a concentration ``rho`` (g/cm^3 of mesophyll)
over the mesophyll thickness ``t_m = thickness_m * 100 * mesophyll_fraction`` (cm)
is the content ``rho * t_m`` (g/cm^2), and only that product (the optical depth) and
``t_m`` reach the spectrum. The mesophyll is water (spec 2.2 adds water's
coefficient as is), so ``water_cm = t_m``, the equivalent water thickness. A leaf is
made from the start leaf by setting the contents and ``t_m`` given (``t_m`` through
``thickness_m``, the mesophyll fraction kept; contents not given kept per area), and
the concentrations ``content / t_m``. Chlorophyll a and b keep the start leaf's
ratio, dry matter (protein + cellulose + lignin) its proportions.

For ``abm97`` the leaf's own per-area pigments are the parameters (its optical
depth ``A * c * 1e-6`` does not depend on ``mesophyll_thickness_cm``, which no
spectrum can tell).

Lobe exponents and refractive indices are the solver's geometry: they may be free,
at the price of preparing the geometry again for every change (about 0.1 s).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from phyllo import _phyllo
from phyllo._errors import bad_input
from phyllo._utils import model_preset

#: The models an inversion fits.
MODELS = ("abm97", "abm97-reduced", "abmb", "abmu", "dorsiventral")


@dataclass(frozen=True)
class Parameter:
    """One fit parameter: key, meaning, unit, default bounds, the box its coarse
    look-up table samples (within the LOPEX93 and ANGERS ranges), a typical size
    (the optimiser's scale) and whether it changes the solver's geometry."""

    key: str
    meaning: str
    unit: str
    bounds: tuple[float, float]
    lut: tuple[float, float] | None
    scale: float
    geometry: bool = False


def _lobe(key: str, meaning: str) -> Parameter:
    return Parameter(key, meaning, "-", (0.0, 1000.0), None, 5.0, geometry=True)


def _index(key: str, meaning: str) -> Parameter:
    return Parameter(key, meaning, "-", (1.0, 3.0), None, 0.1, geometry=True)


_CONTENTS_ABM = (
    Parameter(
        "chlorophyll_ab_ug_cm2",
        "chlorophyll a+b per leaf area (the a:b ratio of the start leaf)",
        "ug/cm^2",
        (0.0, 200.0),
        (5.0, 100.0),
        40.0,
    ),
    Parameter(
        "carotenoids_ug_cm2",
        "carotenoids per leaf area",
        "ug/cm^2",
        (0.0, 50.0),
        (1.0, 25.0),
        8.0,
    ),
    Parameter(
        "water_cm",
        "equivalent water thickness = mesophyll thickness t_m",
        "cm",
        (0.001, 0.1),
        (0.003, 0.05),
        0.01,
    ),
    Parameter(
        "dry_matter_g_cm2",
        "protein + cellulose + lignin per leaf area (their proportions in the "
        "start leaf)",
        "g/cm^2",
        (0.0, 0.05),
        (0.001, 0.02),
        0.005,
    ),
    Parameter(
        "protein_g_cm2", "protein per leaf area", "g/cm^2", (0.0, 0.05), None, 0.002
    ),
    Parameter(
        "cellulose_g_cm2",
        "cellulose per leaf area",
        "g/cm^2",
        (0.0, 0.05),
        None,
        0.002,
    ),
    Parameter(
        "lignin_g_cm2", "lignin per leaf area", "g/cm^2", (0.0, 0.05), None, 0.002
    ),
)

_LOBES_ABM = (
    _lobe("cuticle_undulations", "aspect ratio of the cuticle undulations d_cu"),
    _lobe("epidermis_cell_caps", "aspect ratio of the epidermis cell caps d_ep"),
    _lobe("palisade_cell_caps", "aspect ratio of the palisade cell caps d_pa"),
    _lobe("spongy_cell_caps", "aspect ratio of the spongy cell caps d_sp"),
)

#: The dorsiventral model's own: each face's surface (geometry) and the palisade's
#: shares of the absorbers (absorption only: the same prepared geometry).
_DORSIVENTRAL = (
    _lobe(
        "abaxial_cuticle_undulations",
        "aspect ratio of the abaxial cuticle's undulations",
    ),
    _lobe(
        "abaxial_epidermis_cell_caps",
        "aspect ratio of the abaxial epidermis cell caps",
    ),
    Parameter(
        "palisade_pigment_fraction",
        "the palisade's share of the chlorophylls and carotenoids",
        "-",
        (0.0, 1.0),
        (0.3, 1.0),
        0.2,
    ),
    Parameter(
        "palisade_water_fraction",
        "the palisade's share of the water and dry matter",
        "-",
        (0.0, 1.0),
        (0.3, 1.0),
        0.2,
    ),
)

#: Keys of :data:`_DORSIVENTRAL` whose leaf-file default is another key's value.
_ABAXIAL_DEFAULTS = {
    "abaxial_cuticle_undulations": "cuticle_undulations",
    "abaxial_epidermis_cell_caps": "epidermis_cell_caps",
}

_ABM97 = (
    Parameter(
        "chlorophyll_ug_cm2",
        "chlorophyll a+b per leaf area",
        "ug/cm^2",
        (0.0, 200.0),
        (5.0, 100.0),
        40.0,
    ),
    Parameter(
        "carotenoids_ug_cm2",
        "carotenoids per leaf area",
        "ug/cm^2",
        (0.0, 50.0),
        (1.0, 25.0),
        8.0,
    ),
    _index("eta_c", "refractive index of the cutinised epidermis wall"),
    _lobe("ob", "oblateness of the epidermal cells"),
    _index("eta_m", "refractive index of the mesophyll cell wall"),
    _index("eta_a", "refractive index of the antidermal wall"),
)


def parameters(model: str) -> tuple[Parameter, ...]:
    """The parameters an inversion of ``model`` may fit."""
    if model in ("abmb", "abmu"):
        lobes = _LOBES_ABM if model == "abmb" else _LOBES_ABM[:2] + _LOBES_ABM[3:]
        return _CONTENTS_ABM + lobes
    if model == "dorsiventral":
        return _CONTENTS_ABM + _LOBES_ABM + _DORSIVENTRAL
    if model == "abm97":
        return _ABM97
    if model == "abm97-reduced":
        return _ABM97[:-1]
    raise bad_input(f"invalid model: {model!r} (allowed: {', '.join(MODELS)})")


#: Each model's default free parameters: the identifiable absorbers, no geometry.
DEFAULT_FREE = {
    "abmb": (
        "chlorophyll_ab_ug_cm2",
        "carotenoids_ug_cm2",
        "water_cm",
        "dry_matter_g_cm2",
    ),
    "abmu": (
        "chlorophyll_ab_ug_cm2",
        "carotenoids_ug_cm2",
        "water_cm",
        "dry_matter_g_cm2",
    ),
    "abm97": ("chlorophyll_ug_cm2", "carotenoids_ug_cm2"),
    "abm97-reduced": ("chlorophyll_ug_cm2", "carotenoids_ug_cm2"),
    "dorsiventral": (
        "chlorophyll_ab_ug_cm2",
        "carotenoids_ug_cm2",
        "water_cm",
        "dry_matter_g_cm2",
        "palisade_pigment_fraction",
        "palisade_water_fraction",
    ),
}

#: ``free="structure"``: the default set and the model's geometry (lobe exponents;
#: for abm97 its oblateness and indices), for leaves whose structure is unknown.
STRUCTURE_FREE = {
    model: DEFAULT_FREE[model] + tuple(p.key for p in parameters(model) if p.geometry)
    for model in DEFAULT_FREE
}

#: The start leaf of each model when none is given: its first preset.
DEFAULT_START = {model: model_preset(model) for model in _phyllo.MODELS}

_DRY = ("protein", "cellulose", "lignin")
#: The dorsiventral model's keys that a leaf takes as they are.
_DORSIVENTRAL_KEYS = tuple(p.key for p in _DORSIVENTRAL)
#: a / (a + b) where a start leaf has no chlorophyll to take the ratio from.
_CHL_A_SHARE = 0.75


def _t_m_cm(d: Mapping[str, Any]) -> float:
    return d["thickness_m"] * 100.0 * d["mesophyll_fraction"]


def contents(leaf: _phyllo.Leaf) -> dict[str, float]:
    """A leaf's values of every fit parameter of its model."""
    d = leaf.to_dict()
    if d["model"] in ("abm97", "abm97-reduced"):
        out = {p.key: float(d.get(p.key, 0.0)) for p in parameters(d["model"])}
        return out
    t_m = _t_m_cm(d)
    out = {
        "chlorophyll_ab_ug_cm2": (d["chlorophyll_a_g_cm3"] + d["chlorophyll_b_g_cm3"])
        * t_m
        * 1e6,
        "carotenoids_ug_cm2": d["carotenoids_g_cm3"] * t_m * 1e6,
        "water_cm": t_m,
        "dry_matter_g_cm2": sum(d[f"{k}_g_cm3"] for k in _DRY) * t_m,
    }
    for k in _DRY:
        out[f"{k}_g_cm2"] = d[f"{k}_g_cm3"] * t_m
    for p in parameters(d["model"]):
        if p.geometry or p.key in _DORSIVENTRAL_KEYS:
            default = d.get(_ABAXIAL_DEFAULTS.get(p.key, p.key))
            out[p.key] = float(d.get(p.key, default))
    return out


def derived(leaf: _phyllo.Leaf) -> dict[str, float | None]:
    """The per-area contents in PROSPECT's units (``None`` where the model has no
    such absorber): ``chlorophyll_ab_ug_cm2``, ``carotenoids_ug_cm2``, ``water_cm``,
    ``dry_matter_g_cm2``."""
    c = contents(leaf)
    if leaf.model in ("abm97", "abm97-reduced"):
        return {
            "chlorophyll_ab_ug_cm2": c["chlorophyll_ug_cm2"],
            "carotenoids_ug_cm2": c["carotenoids_ug_cm2"],
            "water_cm": None,
            "dry_matter_g_cm2": None,
        }
    return {k: c[k] for k in DERIVED_KEYS}


#: The keys of :func:`derived`.
DERIVED_KEYS = (
    "chlorophyll_ab_ug_cm2",
    "carotenoids_ug_cm2",
    "water_cm",
    "dry_matter_g_cm2",
)


class LeafMaker:
    """Makes the leaves of a fit: ``make(values)`` sets the free parameters
    (``dict`` key -> value) on the base leaf, as the module's docstring says;
    concentrations are held within the model's table (a bound of the model)."""

    def __init__(self, base: _phyllo.Leaf) -> None:
        self.base = base
        self.model = base.model
        self._dict = base.to_dict()
        self._contents = contents(base)
        self._max = {p["key"]: p["max"] for p in _phyllo.parameters(self.model)}
        #: The fit keys a leaf takes as they are: lobes, indices, the shares.
        self._direct = {
            p.key
            for p in parameters(self.model)
            if p.geometry or p.key in _DORSIVENTRAL_KEYS
        }

    def make(self, values: Mapping[str, float]) -> _phyllo.Leaf:
        if not values:
            return self.base
        if self.model in ("abm97", "abm97-reduced"):
            return self.base.replace(**{k: float(v) for k, v in values.items()})
        d = self._dict
        c = {**self._contents, **values}
        changes: dict[str, float] = {}
        t_m = c["water_cm"]
        changes["thickness_m"] = t_m / 100.0 / d["mesophyll_fraction"]
        a, b = d["chlorophyll_a_g_cm3"], d["chlorophyll_b_g_cm3"]
        share = a / (a + b) if a + b > 0 else _CHL_A_SHARE
        chl = c["chlorophyll_ab_ug_cm2"] * 1e-6 / t_m
        changes["chlorophyll_a_g_cm3"] = chl * share
        changes["chlorophyll_b_g_cm3"] = chl * (1.0 - share)
        changes["carotenoids_g_cm3"] = c["carotenoids_ug_cm2"] * 1e-6 / t_m
        if "dry_matter_g_cm2" in values:
            total = sum(self._contents[f"{k}_g_cm2"] for k in _DRY)
            for k in _DRY:
                share_k = self._contents[f"{k}_g_cm2"] / total if total > 0 else 1 / 3
                changes[f"{k}_g_cm3"] = c["dry_matter_g_cm2"] * share_k / t_m
        else:
            for k in _DRY:
                changes[f"{k}_g_cm3"] = c[f"{k}_g_cm2"] / t_m
        for k in self._direct & values.keys():
            changes[k] = float(values[k])
        for k, v in changes.items():
            changes[k] = min(max(v, 0.0), self._max.get(k, v))
        return self.base.replace(**changes)


def check_free(
    model: str, free: Sequence[str] | None, fixed: Mapping[str, Any]
) -> tuple[str, ...]:
    """The free keys (default :data:`DEFAULT_FREE`), checked: known to the model,
    not repeated, not fixed, and not dry matter beside one of its parts."""
    allowed = [p.key for p in parameters(model)]
    if isinstance(free, str):
        free = [k.strip() for k in free.split(",") if k.strip()]
    elif free is not None and (
        not isinstance(free, (list, tuple)) or not all(isinstance(k, str) for k in free)
    ):
        raise bad_input(
            f"invalid free: {free!r} (allowed: a list of keys or a comma-separated "
            f"string of them, 'default' or 'structure'; keys: {', '.join(allowed)})"
        )
    if free is None or list(free) in (["default"], ["structure"]):
        named = (
            STRUCTURE_FREE
            if free is not None and free[0] == "structure"
            else DEFAULT_FREE
        )
        keys = tuple(k for k in named[model] if k not in fixed)
    else:
        keys = tuple(free)
    if not keys:
        raise bad_input(
            "invalid free: no free parameters (allowed: one or more of "
            f"{', '.join(allowed)})"
        )
    for k in keys:
        if k not in allowed:
            extra = ""
            if model in ("abm97", "abm97-reduced") and k == "mesophyll_thickness_cm":
                extra = "; the spectrum does not depend on it"
            raise bad_input(
                f"invalid free: unknown key {k!r} for {model}{extra} (allowed: "
                f"default, structure, or keys of {', '.join(allowed)})"
            )
        if keys.count(k) > 1:
            raise bad_input(f"invalid free: {k!r} given twice (allowed: once)")
        if k in fixed:
            raise bad_input(
                f"invalid free: {k!r} is also fixed (allowed: a key either free or "
                "fixed)"
            )
    parts = [
        k for k in keys if k in ("protein_g_cm2", "cellulose_g_cm2", "lignin_g_cm2")
    ]
    if "dry_matter_g_cm2" in keys and parts:
        raise bad_input(
            f"invalid free: dry_matter_g_cm2 with {parts[0]} (allowed: dry matter or "
            "its parts, not both)"
        )
    return keys


def apply_fixed(start: _phyllo.Leaf, fixed: Mapping[str, Any]) -> _phyllo.Leaf:
    """The start leaf with ``fixed`` set: fit parameters (per-area contents) or the
    leaf file's own keys (``ValueError`` naming an unknown key)."""
    if not fixed:
        return start
    fit_keys = {p.key for p in parameters(start.model)}
    leaf_keys = set(start.to_dict()) - {"model"}
    own = {}
    fit = {}
    for k, v in fixed.items():
        if k in fit_keys and not (start.model.startswith("abm97") and k in leaf_keys):
            fit[k] = v
        elif k in leaf_keys or k in {p["key"] for p in _phyllo.parameters(start.model)}:
            own[k] = v
        else:
            allowed = sorted(fit_keys | leaf_keys)
            raise bad_input(
                f"invalid fixed: unknown key {k!r} for {start.model} (allowed: one of "
                f"{', '.join(allowed)})"
            )
    for k, v in {**own, **fit}.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            if k == "sieve" and isinstance(v, bool):
                continue
            raise bad_input(f"invalid fixed: {k}={v!r} (allowed: a number)")
    leaf = start.replace(**own) if own else start
    if fit:
        leaf = LeafMaker(leaf).make({k: float(v) for k, v in fit.items()})
    return leaf
