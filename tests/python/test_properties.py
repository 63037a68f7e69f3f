"""Properties over each model's whole parameter box (``phyllo._phyllo.parameters``),
with Hypothesis: for leaves drawn at the box's corners and inside it, every value of
the exact and analog estimators from Python is finite, ``0 <= R, T, A <= 1`` with
``R + T + A = 1``, and the two agree within 4 combined standard errors; random leaf
files parse or are refused with one line. Derandomized: the same examples every run.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import phyllo
from phyllo import _phyllo

RAYS = 10_000
WAVELENGTHS = {
    "abm97": [450.0, 680.0],
    "abmb": [450.0, 1450.0],
    "abmu": [550.0, 2200.0],
}
SETTINGS = settings(
    max_examples=16,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


def _value(p: dict) -> st.SearchStrategy[float]:
    lo, hi = p["min"], p["max"]
    inside = lo if p["min_inclusive"] else lo + (hi - lo) * 1e-9
    log_lo = max(inside, hi * 1e-6)
    return st.one_of(
        st.just(inside),
        st.just(hi),
        st.floats(inside, hi),
        st.floats(math.log(log_lo), math.log(hi)).map(
            lambda v: min(max(math.exp(v), inside), hi)
        ),
    )


def _leaf(model: str) -> st.SearchStrategy[phyllo.Leaf]:
    params = _phyllo.parameters(model)
    values = st.fixed_dictionaries({p["key"]: _value(p) for p in params})
    return values.map(lambda kw: phyllo.Leaf(model=model, **kw))


def _sane(s: phyllo.Spectrum) -> None:
    for side in s:
        r, t, a = side.reflectance, side.transmittance, side.absorptance
        for x in (r, t, a, side.reflectance_se, side.transmittance_se):
            assert np.all(np.isfinite(x))
        for x in (r, t, a):
            assert np.all((x >= 0.0) & (x <= 1.0))
        assert np.all(np.abs(r + t + a - 1.0) < 1e-12)


@pytest.mark.parametrize("model", sorted(WAVELENGTHS))
def test_exact_and_analog_are_sane_and_agree_over_the_box(model):
    wl = WAVELENGTHS[model]

    @SETTINGS
    @given(_leaf(model))
    def check(leaf):
        ex = phyllo.spectrum(leaf, side="both", wavelengths_nm=wl, estimator="exact")
        an = phyllo.spectrum(
            leaf, side="both", wavelengths_nm=wl, estimator="analog", rays=RAYS, seed=3
        )
        _sane(ex)
        _sane(an)
        for e, m in zip(ex, an):
            for y, sy, x, sx in (
                (e.reflectance, e.reflectance_se, m.reflectance, m.reflectance_se),
                (
                    e.transmittance,
                    e.transmittance_se,
                    m.transmittance,
                    m.transmittance_se,
                ),
            ):
                # The Monte Carlo error is at least a fraction's at the exact value.
                sx = np.maximum(sx, np.sqrt(np.clip(y * (1 - y), 0, None) / RAYS))
                assert np.all(np.abs(x - y) <= 4 * np.hypot(sx, sy) + 1e-12), (
                    leaf,
                    x,
                    y,
                )

    check()


@settings(SETTINGS, max_examples=300)
@given(
    st.text(max_size=200) | st.binary(max_size=200).map(lambda b: b.decode("latin-1"))
)
def test_random_leaf_files_parse_or_are_refused_in_one_line(text):
    try:
        phyllo.Leaf.from_toml(text, "random.toml")
    except ValueError as e:
        assert "\n" not in str(e) and len(str(e)) < 400
