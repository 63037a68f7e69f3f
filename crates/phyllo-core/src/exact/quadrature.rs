//! Quadrature rules: Gauss-Legendre on `[0, 1]`, and the Gauss rule of a discrete
//! measure (the disk emitter's distribution of incidence cosines); and the cubic
//! Lagrange weights the lobe tables interpolate with.

use std::sync::OnceLock;

/// The largest Gauss-Legendre order kept in the table.
pub const MAX_ORDER: usize = 64;

/// Gauss-Legendre nodes and weights on `[0, 1]` for `n` points (`1 <= n <= 64`),
/// exact for polynomials of degree `2n - 1`; the weights sum to 1.
///
/// Nodes are the roots of the Legendre polynomial `P_n` by Newton's method from
/// `cos(pi (i + 3/4) / (n + 1/2))`, weights `2 / ((1 - x^2) P_n'(x)^2)`, then mapped
/// from `[-1, 1]`.
pub fn gauss_legendre(n: usize) -> &'static (Vec<f64>, Vec<f64>) {
    static TABLE: OnceLock<Vec<(Vec<f64>, Vec<f64>)>> = OnceLock::new();
    assert!((1..=MAX_ORDER).contains(&n), "Gauss-Legendre order {n}");
    &TABLE.get_or_init(|| (0..=MAX_ORDER).map(compute).collect())[n]
}

fn compute(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            // P_n(z) and P_n'(z) by the three-term recurrence.
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let p = if n == 0 { 1.0 } else { p1 };
            let pm1 = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (z * p - pm1) / (z * z - 1.0);
            let dz = p / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        // Map [-1, 1] -> [0, 1]; node i = 0 is the largest.
        x[n - 1 - i] = 0.5 * (1.0 + z);
        w[n - 1 - i] = 1.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

/// The `q`-point Gauss rule of the discrete measure `sum_i v_i delta(x_i)` (weights
/// `v_i >= 0`, not all zero): nodes and weights (summing to `sum v`) that integrate
/// every polynomial of degree `2q - 1` exactly against it.
///
/// The monic orthogonal polynomials come from the discretised Stieltjes procedure
/// (`pi_{k+1} = (x - a_k) pi_k - b_k pi_{k-1}`, stable on a discrete measure); the
/// nodes are the roots of `pi_q`, bracketed by sign changes on a fine scan of the
/// support and refined by bisection; the weights are `1 / sum_k pi_k(x)^2 / |pi_k|^2`.
/// A measure with fewer than `q` support points gets fewer nodes.
pub fn discrete_gauss(points: &[f64], v: &[f64], q: usize) -> (Vec<f64>, Vec<f64>) {
    let total: f64 = v.iter().sum();
    let lo = points.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = points.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if hi - lo <= 1e-12 * hi.abs().max(1.0) || q <= 1 {
        let mean = points.iter().zip(v).map(|(x, w)| x * w).sum::<f64>() / total;
        return (vec![mean], vec![total]);
    }
    // Work on s in [-1, 1] for conditioning.
    let c = 0.5 * (lo + hi);
    let r = 0.5 * (hi - lo);
    let s: Vec<f64> = points.iter().map(|x| (x - c) / r).collect();
    let mut a = Vec::with_capacity(q);
    let mut b = Vec::with_capacity(q);
    let mut norms = Vec::with_capacity(q);
    let mut prev = vec![0.0; s.len()];
    let mut cur = vec![1.0; s.len()];
    let mut norm_prev = 1.0;
    for k in 0..q {
        let norm: f64 = cur.iter().zip(v).map(|(p, w)| w * p * p).sum();
        if norm <= 1e-300 {
            break;
        }
        let ak = s
            .iter()
            .zip(&cur)
            .zip(v)
            .map(|((x, p), w)| w * x * p * p)
            .sum::<f64>()
            / norm;
        let bk = if k == 0 { 0.0 } else { norm / norm_prev };
        a.push(ak);
        b.push(bk);
        norms.push(norm);
        let next: Vec<f64> = s
            .iter()
            .zip(&cur)
            .zip(&prev)
            .map(|((x, p), pm)| (x - ak) * p - bk * pm)
            .collect();
        prev = cur;
        cur = next;
        norm_prev = norm;
    }
    let q = a.len();
    // pi_k(x) for k = 0..=q at one point.
    let eval = |x: f64, out: &mut Vec<f64>| {
        out.clear();
        out.push(1.0);
        let (mut pm, mut p) = (0.0, 1.0);
        for k in 0..q {
            let pn = (x - a[k]) * p - b[k] * pm;
            pm = p;
            p = pn;
            out.push(p);
        }
    };
    let mut buf = Vec::with_capacity(q + 1);
    let mut f = |x: f64| {
        eval(x, &mut buf);
        buf[q]
    };
    let scan = 4000;
    let mut roots = Vec::with_capacity(q);
    let mut x0 = -1.0 - 1e-9;
    let mut f0 = f(x0);
    for i in 1..=scan {
        let x1 = -1.0 - 1e-9 + (2.0 + 2e-9) * i as f64 / scan as f64;
        let f1 = f(x1);
        if f0 == 0.0 {
            roots.push(x0);
        } else if f0 * f1 < 0.0 {
            let (mut l, mut h, mut fl) = (x0, x1, f0);
            for _ in 0..200 {
                let m = 0.5 * (l + h);
                let fm = f(m);
                if fm == 0.0 || h - l < 1e-15 {
                    l = m;
                    h = m;
                    break;
                }
                if fl * fm < 0.0 {
                    h = m;
                } else {
                    l = m;
                    fl = fm;
                }
            }
            roots.push(0.5 * (l + h));
        }
        x0 = x1;
        f0 = f1;
    }
    let mut nodes = Vec::with_capacity(roots.len());
    let mut weights = Vec::with_capacity(roots.len());
    for &x in &roots {
        eval(x, &mut buf);
        let inv: f64 = (0..q).map(|k| buf[k] * buf[k] / norms[k]).sum();
        nodes.push(c + r * x);
        weights.push(1.0 / inv);
    }
    (nodes, weights)
}

/// Cubic Lagrange weights at `x` (in table steps) on a table of `len` nodes: the first
/// of the four nodes used and their weights (the stencil shifted inside at the ends).
#[inline]
pub fn lagrange4(x: f64, len: usize) -> (usize, [f64; 4]) {
    let i0 = (x.floor() as isize - 1).clamp(0, len as isize - 4) as usize;
    let t = x - i0 as f64;
    (
        i0,
        [
            -(t - 1.0) * (t - 2.0) * (t - 3.0) / 6.0,
            t * (t - 2.0) * (t - 3.0) / 2.0,
            -t * (t - 1.0) * (t - 3.0) / 2.0,
            t * (t - 1.0) * (t - 2.0) / 6.0,
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        for n in [1, 2, 5, 8, 16, 33, 64] {
            let (x, w) = gauss_legendre(n);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-14);
            for d in 0..(2 * n).min(40) {
                let s: f64 = x.iter().zip(w).map(|(x, w)| w * x.powi(d as i32)).sum();
                assert!((s - 1.0 / (d as f64 + 1.0)).abs() < 1e-13, "n={n} d={d}");
            }
        }
    }

    #[test]
    fn discrete_gauss_matches_the_moments_of_its_measure() {
        // A lumpy measure on [0.3, 0.9].
        let x: Vec<f64> = (0..500).map(|i| 0.3 + 0.6 * (i as f64 / 499.0)).collect();
        let v: Vec<f64> = x.iter().map(|x| (1.0 + (10.0 * x).sin()).powi(2)).collect();
        for q in [2, 4, 7] {
            let (nodes, weights) = discrete_gauss(&x, &v, q);
            assert_eq!(nodes.len(), q);
            for d in 0..2 * q {
                let exact: f64 = x.iter().zip(&v).map(|(x, v)| v * x.powi(d as i32)).sum();
                let rule: f64 = nodes
                    .iter()
                    .zip(&weights)
                    .map(|(x, w)| w * x.powi(d as i32))
                    .sum();
                assert!(((rule - exact) / exact).abs() < 1e-10, "q={q} d={d}");
            }
            assert!(weights.iter().all(|&w| w > 0.0));
        }
    }
}
