//! Small dense linear algebra for the exact solver: square row-major matrices, their
//! product, LU factorisation with partial pivoting, and solves from the left (`H^-1 b`)
//! and from the right (`W H^-1`).
//!
//! The matrices are the `N x N` blocks of one interface's transfer (`N` = grid cells,
//! 16-128), so a hand-written kernel is enough; a general library would add build time
//! without exploiting the block-tridiagonal structure, which `chain.rs` does by hand.
//! The `O(N^3)` loops are compiled twice, portably and for AVX2 + FMA (chosen at run
//! time), as the path-reuse estimator does.

use std::ops::{Index, IndexMut};

/// A square matrix, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Mat {
    n: usize,
    a: Vec<f64>,
}

impl Mat {
    /// The `n x n` zero matrix.
    pub fn zeros(n: usize) -> Mat {
        Mat {
            n,
            a: vec![0.0; n * n],
        }
    }

    /// The identity.
    pub fn identity(n: usize) -> Mat {
        let mut m = Mat::zeros(n);
        for i in 0..n {
            m[(i, i)] = 1.0;
        }
        m
    }

    /// Order `n`.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Row `i`.
    #[inline]
    pub fn row(&self, i: usize) -> &[f64] {
        &self.a[i * self.n..(i + 1) * self.n]
    }

    /// Row `i`, mutable.
    #[inline]
    pub fn row_mut(&mut self, i: usize) -> &mut [f64] {
        &mut self.a[i * self.n..(i + 1) * self.n]
    }

    /// `y = M x`.
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        (0..self.n)
            .map(|i| self.row(i).iter().zip(x).map(|(a, b)| a * b).sum())
            .collect()
    }

    /// `diag(d) M`: row `i` scaled by `d_i`.
    pub fn scale_rows(&mut self, d: &[f64]) {
        for (i, &s) in d.iter().enumerate() {
            self.row_mut(i).iter_mut().for_each(|v| *v *= s);
        }
    }

    /// `M diag(d)`: column `j` scaled by `d_j`.
    pub fn scale_columns(&mut self, d: &[f64]) {
        for i in 0..self.n {
            self.row_mut(i).iter_mut().zip(d).for_each(|(v, s)| *v *= s);
        }
    }

    /// The transpose.
    pub fn transpose(&self) -> Mat {
        let mut t = Mat::zeros(self.n);
        for i in 0..self.n {
            for j in 0..self.n {
                t[(j, i)] = self[(i, j)];
            }
        }
        t
    }

    /// `self += o`.
    pub fn add(&mut self, o: &Mat) {
        self.a.iter_mut().zip(&o.a).for_each(|(a, b)| *a += b);
    }

    /// `self * o`.
    pub fn mul(&self, o: &Mat) -> Mat {
        let mut c = Mat::zeros(self.n);
        dispatch(|| matmul_kernel(self, o, &mut c));
        c
    }
}

impl Index<(usize, usize)> for Mat {
    type Output = f64;
    #[inline]
    fn index(&self, (i, j): (usize, usize)) -> &f64 {
        &self.a[i * self.n + j]
    }
}

impl IndexMut<(usize, usize)> for Mat {
    #[inline]
    fn index_mut(&mut self, (i, j): (usize, usize)) -> &mut f64 {
        &mut self.a[i * self.n + j]
    }
}

/// Run `f` compiled for AVX2 + FMA when the CPU has them.
#[inline(always)]
fn dispatch<F: FnOnce()>(f: F) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports the features the function is compiled for.
            unsafe { with_avx2(f) };
            return;
        }
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn with_avx2<F: FnOnce()>(f: F) {
    f()
}

/// `row += s * x`.
#[inline(always)]
fn axpy(row: &mut [f64], s: f64, x: &[f64]) {
    for (r, v) in row.iter_mut().zip(x) {
        *r += s * v;
    }
}

#[inline(always)]
fn matmul_kernel(a: &Mat, b: &Mat, c: &mut Mat) {
    let n = a.n;
    for i in 0..n {
        let ci = &mut c.a[i * n..(i + 1) * n];
        for k in 0..n {
            let s = a.a[i * n + k];
            if s != 0.0 {
                axpy(ci, s, &b.a[k * n..(k + 1) * n]);
            }
        }
    }
}

/// An LU factorisation `P H = L U` with partial pivoting (`L` unit lower, stored with
/// `U` in one matrix; `piv[k]` the row swapped with row `k` at step `k`).
#[derive(Debug, Clone)]
pub struct Lu {
    lu: Mat,
    piv: Vec<usize>,
}

impl Lu {
    /// Factorise `h`.
    pub fn new(mut h: Mat) -> Lu {
        let n = h.n;
        let mut piv = vec![0; n];
        dispatch(|| {
            for k in 0..n {
                let mut p = k;
                let mut best = h.a[k * n + k].abs();
                for i in k + 1..n {
                    let v = h.a[i * n + k].abs();
                    if v > best {
                        best = v;
                        p = i;
                    }
                }
                piv[k] = p;
                if p != k {
                    for j in 0..n {
                        h.a.swap(k * n + j, p * n + j);
                    }
                }
                let d = h.a[k * n + k];
                if d == 0.0 {
                    continue;
                }
                let (top, rest) = h.a.split_at_mut((k + 1) * n);
                let pivot_row = &top[k * n + k + 1..(k + 1) * n];
                for i in 0..n - k - 1 {
                    let row = &mut rest[i * n..(i + 1) * n];
                    let l = row[k] / d;
                    row[k] = l;
                    if l != 0.0 {
                        axpy(&mut row[k + 1..], -l, pivot_row);
                    }
                }
            }
        });
        Lu { lu: h, piv }
    }

    /// `H^-1 b`, in place.
    pub fn solve(&self, b: &mut [f64]) {
        let n = self.lu.n;
        for k in 0..n {
            b.swap(k, self.piv[k]);
        }
        for i in 0..n {
            let row = self.lu.row(i);
            let s: f64 = row[..i].iter().zip(&b[..i]).map(|(l, x)| l * x).sum();
            b[i] -= s;
        }
        for i in (0..n).rev() {
            let row = self.lu.row(i);
            let s: f64 = row[i + 1..].iter().zip(&b[i + 1..]).map(|(u, x)| u * x).sum();
            b[i] = (b[i] - s) / row[i];
        }
    }

    /// `W H^-1`: each row `x` of the result solves `x H = w`, i.e. `H^T x^T = w^T`
    /// with `H^T = U^T L^T P`, solved for all rows at once on `W^T`.
    pub fn right_solve(&self, w: &Mat) -> Mat {
        let n = self.lu.n;
        let lu = &self.lu;
        let mut b = w.transpose(); // column r of b is row r of w
        dispatch(|| {
            // U^T z = w: forward, row j of b from rows i < j.
            for j in 0..n {
                let (done, rest) = b.a.split_at_mut(j * n);
                let bj = &mut rest[..n];
                for i in 0..j {
                    let u = lu.a[i * n + j];
                    if u != 0.0 {
                        axpy(bj, -u, &done[i * n..(i + 1) * n]);
                    }
                }
                let d = lu.a[j * n + j];
                bj.iter_mut().for_each(|v| *v /= d);
            }
            // L^T v = z: backward, row j of b from rows i > j.
            for j in (0..n).rev() {
                let (head, tail) = b.a.split_at_mut((j + 1) * n);
                let bj = &mut head[j * n..];
                for i in j + 1..n {
                    let l = lu.a[i * n + j];
                    if l != 0.0 {
                        axpy(bj, -l, &tail[(i - j - 1) * n..(i - j) * n]);
                    }
                }
            }
        });
        // x = P^T v: undo the swaps in reverse order.
        for k in (0..n).rev() {
            let p = self.piv[k];
            if p != k {
                for c in 0..n {
                    b.a.swap(k * n + c, p * n + c);
                }
            }
        }
        b.transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn test_matrix(n: usize, seed: u64) -> Mat {
        let mut m = Mat::zeros(n);
        let mut s = seed;
        for i in 0..n {
            for j in 0..n {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                m[(i, j)] = ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5;
            }
            m[(i, i)] += if i % 3 == 0 { 0.0 } else { 2.0 };
        }
        m
    }

    #[test]
    fn product_and_solves_agree_with_the_definitions() {
        for n in [1, 2, 7, 33] {
            let a = test_matrix(n, 1);
            let b = test_matrix(n, 2);
            let c = a.mul(&b);
            for i in 0..n {
                for j in 0..n {
                    let s: f64 = (0..n).map(|k| a[(i, k)] * b[(k, j)]).sum();
                    assert!((c[(i, j)] - s).abs() < 1e-12);
                }
            }
            let lu = Lu::new(a.clone());
            let x: Vec<f64> = (0..n).map(|i| i as f64 - 1.5).collect();
            let mut y = a.apply(&x);
            lu.solve(&mut y);
            for (u, v) in x.iter().zip(&y) {
                assert!((u - v).abs() < 1e-10, "{u} {v}");
            }
            // (W A^-1) A = W
            let v = lu.right_solve(&b);
            let back = v.mul(&a);
            for i in 0..n {
                for j in 0..n {
                    assert!((back[(i, j)] - b[(i, j)]).abs() < 1e-10);
                }
            }
        }
    }
}
