//! What light meets between two grid layers: one interface met from one side, or two
//! interfaces around a collapsed clear layer, with its Fresnel outcome at each cosine
//! and Snell's law as a conservative remap between the two layers' grids.
//!
//! Refraction sends the mass of arrival cell `j` by the remap
//! `P[m, j] = int_{cell j, cos_t(mu) in cell m} (1 - F(mu)) rho_j(mu) dmu` (`rho_j` the
//! cell's density model, unit mass). `P` is integrated in the cosine of the less dense
//! medium, where `cos_t` and `1 - F` are smooth, on the intervals between the images
//! of both grids' boundaries, with a substitution that absorbs the square roots at
//! their ends (`grid::ends_absorbed`). Fresnel itself is `crate::fresnel`.

use super::grid::{ends_absorbed, Grid};
use crate::fresnel::fresnel;
use crate::snell;
use crate::stack::Face;

/// What light meets between two layers of the grid solver: one interface met from one
/// side, or two interfaces around a clear layer in which nothing is perturbed (a
/// *collapsed* layer, solved exactly at each cosine by the incoherent series).
#[derive(Debug, Clone)]
pub(crate) enum Junction {
    /// One interface.
    Plain(Face),
    /// `first` (met on arrival), then inside the collapsed layer `far` (toward the
    /// other side) and `back` (the first interface met from inside). Only the direct
    /// reflection off `first` may carry a lobe.
    Composite { first: Face, back: Face, far: Face },
}

impl Junction {
    pub(super) fn first(&self) -> &Face {
        match self {
            Junction::Plain(f) => f,
            Junction::Composite { first, .. } => first,
        }
    }

    /// `n1 / n2` of Snell's law from the arrival medium to the refracted one.
    pub(super) fn eta(&self) -> f64 {
        match self {
            Junction::Plain(f) => f.n1 / f.n2,
            Junction::Composite { first, far, .. } => (first.n1 / first.n2) * (far.n1 / far.n2),
        }
    }

    /// Lobe exponent of the refraction.
    pub(super) fn lobe_t(&self) -> Option<f64> {
        match self {
            Junction::Plain(f) => f.lobe_t.map(|l| l.exponent),
            Junction::Composite { .. } => None,
        }
    }

    /// `(direct reflection, reflection back through the collapsed layer,
    /// transmission)` at arrival cosine `mu`; they sum to 1.
    pub(crate) fn split(&self, mu: f64) -> (f64, f64, f64) {
        match self {
            Junction::Plain(f) => {
                let r = fresnel(mu, f.n1, f.n2).reflectance;
                (r, 0.0, 1.0 - r)
            }
            Junction::Composite { first, back, far } => {
                let f1 = fresnel(mu, first.n1, first.n2);
                if f1.reflectance >= 1.0 {
                    return (1.0, 0.0, 0.0);
                }
                let r2 = fresnel(f1.cos_t, far.n1, far.n2).reflectance;
                let rb = fresnel(f1.cos_t, back.n1, back.n2).reflectance;
                let d = 1.0 - rb * r2;
                if d <= 0.0 {
                    return (f1.reflectance, 1.0 - f1.reflectance, 0.0);
                }
                let enter = 1.0 - f1.reflectance;
                let through = enter * r2 * (1.0 - rb) / d;
                (f1.reflectance, through, enter - through)
            }
        }
    }

    /// Arrival cosines where the outcome has a kink: critical angles met on the way.
    pub(super) fn kinks(&self) -> Vec<f64> {
        match self {
            Junction::Plain(f) => snell::critical_cos(f.eta).into_iter().collect(),
            Junction::Composite { first, far, .. } => {
                let mut k: Vec<f64> = snell::critical_cos(first.eta).into_iter().collect();
                if let Some(c) = snell::critical_cos(far.eta) {
                    // The arrival cosine refracted to c by `first` (Snell backwards).
                    let s2 = snell::sin2_i(first.eta, c);
                    if s2 < 1.0 {
                        k.push(snell::cos_t(s2));
                    }
                }
                k
            }
        }
    }
}

/// The refraction remap of `junction` from grid `arrival` to grid `refracted` as
/// `(m, j, P[m, j])` (see the module documentation); `kinks` are arrival cosines where
/// the transmission has a kink, cut at as well.
pub(super) fn remap(
    junction: &Junction,
    kinks: &[f64],
    arrival: &Grid,
    refracted: &Grid,
) -> Vec<(usize, usize, f64)> {
    let eta = junction.eta();
    // u: the cosine in the less dense medium; mu(u) on the arrival side, dmu/du.
    let dense_arrival = eta > 1.0;
    let k = eta.max(1.0 / eta);
    let to_less = |v: f64| snell::cos_t(snell::sin2_t(k, v));
    let arrival_u: Vec<f64> = (0..=arrival.n())
        .map(|j| {
            let b = arrival.bound(j);
            if dense_arrival {
                to_less(b)
            } else {
                b
            }
        })
        .collect();
    let refracted_u: Vec<f64> = (0..=refracted.n())
        .map(|m| {
            let b = refracted.bound(m);
            if dense_arrival || eta == 1.0 {
                b
            } else {
                to_less(b)
            }
        })
        .collect();
    let mut cuts: Vec<f64> = arrival_u.iter().chain(&refracted_u).copied().collect();
    cuts.extend(
        kinks
            .iter()
            .map(|&m| if dense_arrival { to_less(m) } else { m }),
    );
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let mut out: Vec<(usize, usize, f64)> = Vec::with_capacity(arrival.n() + refracted.n());
    for pair in cuts.windows(2) {
        let (lo, hi) = (pair[0], pair[1]);
        if hi <= lo {
            continue;
        }
        let mid = 0.5 * (lo + hi);
        let j = (arrival_u.partition_point(|&b| b <= mid)).clamp(1, arrival.n()) - 1;
        let m = (refracted_u.partition_point(|&b| b <= mid)).clamp(1, refracted.n()) - 1;
        // Integrate over the arrival cosines of the interval in the cell's own
        // variable, where its density is uniform.
        let var = arrival.var(j);
        let dv = var.v(arrival.bound(j + 1)) - var.v(arrival.bound(j));
        let mu_of = |u: f64| {
            if dense_arrival {
                snell::cos_t(snell::sin2_i(eta, u))
            } else {
                u
            }
        };
        let (va, vb) = (var.v(mu_of(lo)), var.v(mu_of(hi)));
        let v = if eta == 1.0 && matches!(junction, Junction::Plain(_)) {
            (vb - va) / dv
        } else {
            ends_absorbed(va, vb, |x| junction.split(var.mu(x)).2) / dv
        };
        match out.last_mut() {
            Some(last) if last.0 == m && last.1 == j => last.2 += v,
            _ => out.push((m, j, v)),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remap_transmits_what_fresnel_does_not_reflect() {
        let grid = Grid::uniform(40);
        let split = Grid::layer(40, &[(0.6, 0.8)], &[0.3333, 0.81]);
        for (n1, n2) in [
            (1.0, 1.5),
            (1.5, 1.0),
            (1.41, 1.0),
            (1.0, 1.42),
            (1.6, 1.41),
        ] {
            for (from, to) in [(&grid, &grid), (&split, &grid), (&grid, &split)] {
                let face = Face {
                    n1,
                    n2,
                    eta: n1 / n2,
                    lobe_r: None,
                    lobe_t: None,
                };
                let j = Junction::Plain(face);
                let p = remap(&j, &j.kinks(), from, to);
                let mut col = vec![0.0; from.n()];
                for &(_, j, v) in &p {
                    col[j] += v;
                }
                // The column sum is the average of 1 - F over the cell by its density
                // model (here by a fine midpoint rule in v, which the critical angle's
                // square root slows down).
                for (j, c) in col.iter().enumerate() {
                    let m = 20_000;
                    let v = from.var(j);
                    let (a, b) = (v.v(from.bound(j)), v.v(from.bound(j + 1)));
                    let expect = (0..m)
                        .map(|i| {
                            let mu = v.mu(a + (b - a) * (i as f64 + 0.5) / m as f64);
                            1.0 - fresnel(mu, n1, n2).reflectance
                        })
                        .sum::<f64>()
                        / m as f64;
                    assert!(
                        (c - expect).abs() < 1e-7,
                        "{n1}->{n2} cell {j}: {c} vs {expect}"
                    );
                }
                // Mass lands where Snell sends it.
                for &(m, j, v) in &p {
                    if v > 0.0 {
                        let t_lo = fresnel(from.bound(j), n1, n2).cos_t;
                        let t_hi = fresnel(from.bound(j + 1), n1, n2).cos_t;
                        assert!(to.bound(m) <= t_hi + 1e-12 && to.bound(m + 1) >= t_lo - 1e-12);
                    }
                }
            }
        }
    }
}
