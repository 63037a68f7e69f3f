"""The fit: weighted least squares of the exact solver's spectrum against the
measured one, bounded, from the best candidates of a coarse look-up table.

1. **Look-up table.** The free absorbers are sampled on a scrambled Sobol sequence
   (seeded: the same fit every time), log-uniform within the LOPEX93/ANGERS box of
   each parameter (:class:`~phyllo.invert._params.Parameter.lut`), plus the start
   leaf; each candidate is solved at about 24 of the fit's wavelengths (a second,
   coarse prepared geometry, ~2 ms a candidate) and ranked by its weighted misfit.
   Geometry parameters stay at the start leaf's values in the table.
2. **Least squares.** ``scipy.optimize.least_squares`` (trust-region reflective,
   bounds) from the best ``starts`` candidates, each parameter scaled by its typical
   size; the Jacobian by forward differences, its n leaves solved in one parallel
   batch (:meth:`phyllo.Prepared.spectra`). Coarse to fine: each start is fitted
   first at the look-up table's wavelengths, then at all of them. The lowest cost
   wins. (The solves are over 95% of the time, so the optimiser's own cost does
   not matter: a compiled one would gain nothing.)
3. **Uncertainty.** At the optimum, with the weighted Jacobian ``J`` and ``m``
   residuals for ``n`` parameters, the covariance is ``s^2 (J^T J)^-1`` with
   ``s^2 = sum(w r^2) / (m - n)`` (the residual noise; weights are taken as relative
   inverse variances), or ``(J^T J / sigma^2 + P)^-1`` with a known ``noise_sd``
   ``sigma`` and a Gaussian prior's precision ``P``. Where the misfit is the
   model's own (a real leaf the model cannot match), the residuals are not
   independent noise and these standard deviations are lower bounds.

The exact solver's geometry (indices, lobes) is prepared once per distinct geometry
and kept in a small cache, so a batch of spectra with one start leaf prepares once.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from phyllo import _phyllo
from phyllo._geometry_cache import GeometryCache
from phyllo.invert._params import LeafMaker, Parameter
from phyllo.measured import MeasuredFaces
from phyllo.spectrophotometer import Prepared

#: Candidates of the coarse look-up table (a power of two, for Sobol's balance).
LUT_SIZE = 32
#: About how many wavelengths the look-up table solves.
LUT_WAVELENGTHS = 24
#: Forward-difference step, relative to each parameter's typical size.
FD_STEP = 1e-4

#: The optimiser's tolerances on steps, cost and gradient (relative), at all the
#: wavelengths and at the coarse stage's few. At 1e-4 the fitted values of the
#: LOPEX93 dicots lie within 0.11 standard deviations of those at 1e-8, for a
#: third fewer steps.
TOL = 1e-4
COARSE_TOL = 1e-3
#: Whether least squares runs at the coarse wavelengths first.
COARSE_TO_FINE = True

#: The prepared geometries the fits keep.
CACHE = GeometryCache(8)


@dataclass
class Problem:
    """One fit: the measured values, the leaves it makes, the solver settings."""

    measured: MeasuredFaces
    maker: LeafMaker
    free: tuple[Parameter, ...]
    bounds: tuple[np.ndarray, np.ndarray]
    settings: dict[str, Any]
    prior: dict[str, tuple[float, float]]
    noise_sd: float | None
    evaluations: int = 0
    _last: Any = field(default=None, repr=False)

    @property
    def geometry_free(self) -> bool:
        return any(p.geometry for p in self.free)

    def leaves(self, xs: Sequence[np.ndarray]) -> list[_phyllo.Leaf]:
        return [
            self.maker.make({p.key: float(v) for p, v in zip(self.free, x)}) for x in xs
        ]

    def solve(
        self, xs: Sequence[np.ndarray], w: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """R and T, arrays (len(xs), faces, wavelengths), at the fit's wavelengths
        (or ``w``, a subset): one batch per distinct geometry, every face of it."""
        full = w is None
        w = self.measured.wavelength_nm if w is None else w
        if full and len(xs) == 1 and self._last is not None:
            key, r, t = self._last
            if key == xs[0].tobytes():
                return r, t
        leaves = self.leaves(xs)
        self.evaluations += len(leaves)
        groups: dict[int, list[int]] = {}
        prepared: dict[int, Prepared] = {}
        for i, leaf in enumerate(leaves):
            p = CACHE.get(leaf, self.settings, w)
            groups.setdefault(id(p), []).append(i)
            prepared[id(p)] = p
        faces = len(self.measured.faces)
        r = np.empty((len(leaves), faces, len(w)))
        t = np.empty((len(leaves), faces, len(w)))
        for pid, idx in groups.items():
            out = prepared[pid].spectra([leaves[i] for i in idx])
            r[idx] = out["reflectance"]
            t[idx] = out["transmittance"]
        if full and len(xs) == 1:
            self._last = (xs[0].tobytes(), r, t)
        return r, t

    def residuals(
        self, r: np.ndarray, t: np.ndarray, m: MeasuredFaces | None = None
    ) -> np.ndarray:
        """Weighted residuals ``sqrt(w) (model - measured)``, face by face R then T,
        rows per candidate."""
        m = self.measured if m is None else m
        parts = []
        for k, face in enumerate(m.faces):
            sw = np.sqrt(face.weight)
            if face.reflectance is not None:
                parts.append((r[:, k] - face.reflectance) * sw)
            if face.transmittance is not None:
                parts.append((t[:, k] - face.transmittance) * sw)
        return np.concatenate(parts, axis=-1)


def _scipy() -> None:
    """``ImportError`` saying how to install scipy, if it is missing."""
    try:
        import scipy  # noqa: F401
    except ImportError:
        raise ImportError(
            "phyllo.invert needs scipy: pip install scipy (or pip install "
            "'phyllo[invert]')"
        ) from None


def _lut_starts(
    problem: Problem, x0: np.ndarray, starts: int, seed: int
) -> list[np.ndarray]:
    """The best ``starts`` points of the coarse look-up table (with ``x0`` in it)."""
    from scipy.stats import qmc

    sampled = [i for i, p in enumerate(problem.free) if p.lut is not None]
    if not sampled:
        return [x0]
    coarse = _coarse(problem.measured)
    u = qmc.Sobol(len(sampled), scramble=True, seed=seed).random(LUT_SIZE)
    lo, hi = problem.bounds
    cands = [x0]
    for row in u:
        x = x0.copy()
        for j, i in enumerate(sampled):
            a, b = problem.free[i].lut
            v = float(np.exp(np.log(a) + row[j] * (np.log(b) - np.log(a))))
            x[i] = min(max(v, lo[i]), hi[i])
        cands.append(x)
    r, t = problem.solve(cands, coarse.wavelength_nm)
    cost = (problem.residuals(r, t, coarse) ** 2).sum(axis=1)
    order = np.argsort(cost, kind="stable")
    return [cands[i] for i in order[:starts]]


def _prior_terms(
    problem: Problem, x: np.ndarray, sigma: float
) -> tuple[np.ndarray, np.ndarray]:
    """Residuals and Jacobian rows of the Gaussian prior, in units of the data's
    ``sigma`` (so that the summed squares are ``chi^2 sigma^2``)."""
    rows = []
    res = []
    for i, p in enumerate(problem.free):
        if p.key in problem.prior:
            mean, sd = problem.prior[p.key]
            res.append(sigma * (x[i] - mean) / sd)
            row = np.zeros(len(x))
            row[i] = sigma / sd
            rows.append(row)
    return np.array(res), np.array(rows).reshape(len(rows), len(x))


def _coarse(m: MeasuredFaces) -> MeasuredFaces:
    """About :data:`LUT_WAVELENGTHS` of the measured wavelengths, evenly spread."""
    step = max(1, len(m.wavelength_nm) // LUT_WAVELENGTHS)
    return m.select(m.wavelength_nm[::step]) if step > 1 else m


def _lsq(
    problem: Problem,
    start: np.ndarray,
    scale: np.ndarray,
    sigma_prior: float | None,
    tol: float,
) -> Any:
    """One bounded least-squares run (scipy's result)."""
    from scipy.optimize import least_squares

    h = FD_STEP * scale
    lo, hi = problem.bounds
    cache: dict[bytes, np.ndarray] = {}
    with_prior = sigma_prior is not None and bool(problem.prior)

    def data(x: np.ndarray) -> np.ndarray:
        k = x.tobytes()
        if k not in cache:
            r, t = problem.solve([x])
            cache.clear()
            cache[k] = problem.residuals(r, t)[0]
        return cache[k]

    def fun(x: np.ndarray) -> np.ndarray:
        f = data(x)
        if with_prior:
            f = np.concatenate([f, _prior_terms(problem, x, sigma_prior)[0]])
        return f

    def jac(x: np.ndarray) -> np.ndarray:
        f0 = data(x)
        xs = []
        steps = []
        for i in range(len(x)):
            xi = x.copy()
            # Step away from the nearer bound so that no point leaves the box.
            s = h[i] if x[i] + h[i] <= hi[i] else -h[i]
            xi[i] += s
            xs.append(xi)
            steps.append(s)
        r, t = problem.solve(xs)
        j = ((problem.residuals(r, t) - f0) / np.array(steps)[:, None]).T
        if with_prior:
            j = np.vstack([j, _prior_terms(problem, x, sigma_prior)[1]])
        return j

    return least_squares(
        fun,
        start,
        jac=jac,
        bounds=(lo, hi),
        x_scale=scale,
        method="trf",
        xtol=tol,
        ftol=tol,
        gtol=tol,
        max_nfev=100,
    )


def least_squares_fit(
    problem: Problem,
    x0: np.ndarray,
    *,
    starts: int = 1,
    seed: int = 0,
    sigma_prior: float | None = None,
) -> dict[str, Any]:
    """Fit; returns ``x``, ``fun`` (data residuals), ``jac`` (data), ``cost``,
    ``status``, ``message``.

    Coarse to fine: each start is first fitted at the look-up table's few
    wavelengths (a few ms a spectrum), then at all of them, which then takes two or
    three steps instead of seven or eight."""
    _scipy()
    scale = np.array([max(p.scale, abs(v)) for p, v in zip(problem.free, x0)])
    coarse = _coarse(problem.measured)
    two_stage = COARSE_TO_FINE and len(coarse.wavelength_nm) * 2 < len(
        problem.measured.wavelength_nm
    )
    rough = dataclasses.replace(problem, measured=coarse, evaluations=0, _last=None)
    best = None
    for start in _lut_starts(problem, x0, starts, seed):
        if two_stage:
            start = _lsq(rough, start, scale, sigma_prior, COARSE_TOL).x
        res = _lsq(problem, start, scale, sigma_prior, TOL)
        if best is None or res.cost < best.cost:
            best = res
    problem.evaluations += rough.evaluations
    m = len(problem.residuals(*problem.solve([best.x]))[0])
    return {
        "x": best.x,
        "fun": best.fun[:m],
        # scipy's Jacobian at the solution, data rows only (no extra solves).
        "jac": best.jac[:m],
        "nfev": int(best.nfev),
        "njev": int(best.njev),
        "cost": float(best.cost),
        "status": int(best.status),
        "message": str(best.message),
    }


def covariance(
    problem: Problem, fit: Mapping[str, Any], sigma: float | None
) -> tuple[np.ndarray, float]:
    """The parameters' covariance at the optimum and the noise ``sigma`` used (the
    residual noise where ``sigma`` is None)."""
    r = fit["fun"]
    j = fit["jac"]
    m, n = j.shape
    if sigma is None:
        sigma = float(np.sqrt((r @ r) / max(m - n, 1)))
        # A fit that matches to the last bit (noise-free data of the start leaf) has
        # no residual noise to scale by: the rounding of a fraction near 1 instead.
        sigma = max(sigma, float(np.finfo(float).eps))
    info = j.T @ j / sigma**2
    for i, p in enumerate(problem.free):
        if p.key in problem.prior:
            info[i, i] += 1.0 / problem.prior[p.key][1] ** 2
    cov = np.linalg.pinv(info, rcond=1e-12, hermitian=True)
    # A parameter the spectrum does not depend on (a zero column) has no finite
    # standard deviation: NaN, not pinv's 0.
    norms = np.linalg.norm(j, axis=0)
    flat = norms <= 1e-9 * max(float(norms.max()), np.finfo(float).tiny)
    cov[flat, :] = np.nan
    cov[:, flat] = np.nan
    return cov, sigma


def run(problem: Problem, x0: np.ndarray, *, starts: int, seed: int) -> dict[str, Any]:
    """The whole fit of one problem: the fit (twice with a prior and an unknown
    noise: once to estimate the noise, once with the prior in its units), the
    covariance and the time it took."""
    t0 = time.perf_counter()
    sigma = problem.noise_sd
    if problem.prior and sigma is None:
        first = least_squares_fit(problem, x0, starts=starts, seed=seed)
        _, sigma = covariance(problem, first, None)
        x0 = first["x"]
        starts = 1
    fit = least_squares_fit(problem, x0, starts=starts, seed=seed, sigma_prior=sigma)
    cov, sigma = covariance(problem, fit, sigma)
    fit["covariance"] = cov
    fit["sigma"] = sigma
    fit["seconds"] = time.perf_counter() - t0
    fit["evaluations"] = problem.evaluations
    return fit
