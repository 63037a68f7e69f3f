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

/// A matrix, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Mat {
    rows: usize,
    cols: usize,
    a: Vec<f64>,
}

impl Mat {
    /// The `rows x cols` zero matrix.
    pub fn new(rows: usize, cols: usize) -> Mat {
        Mat {
            rows,
            cols,
            a: vec![0.0; rows * cols],
        }
    }

    /// The `n x n` zero matrix.
    pub fn zeros(n: usize) -> Mat {
        Mat::new(n, n)
    }

    /// The identity.
    pub fn identity(n: usize) -> Mat {
        let mut m = Mat::zeros(n);
        for i in 0..n {
            m[(i, i)] = 1.0;
        }
        m
    }

    /// Rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Row `i`.
    #[inline]
    pub fn row(&self, i: usize) -> &[f64] {
        &self.a[i * self.cols..(i + 1) * self.cols]
    }

    /// Row `i`, mutable.
    #[inline]
    pub fn row_mut(&mut self, i: usize) -> &mut [f64] {
        &mut self.a[i * self.cols..(i + 1) * self.cols]
    }

    /// `y = M x`.
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        (0..self.rows).map(|i| dot(self.row(i), x)).collect()
    }

    /// `diag(d) M`: row `i` scaled by `d_i`.
    pub fn scale_rows(&mut self, d: &[f64]) {
        for (i, &s) in d.iter().enumerate() {
            self.row_mut(i).iter_mut().for_each(|v| *v *= s);
        }
    }

    /// `M diag(d)`: column `j` scaled by `d_j`.
    pub fn scale_columns(&mut self, d: &[f64]) {
        for i in 0..self.rows {
            self.row_mut(i).iter_mut().zip(d).for_each(|(v, s)| *v *= s);
        }
    }

    /// The transpose.
    pub fn transpose(&self) -> Mat {
        let mut t = Mat::new(self.cols, self.rows);
        for i in 0..self.rows {
            for j in 0..self.cols {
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
        assert_eq!(self.cols, o.rows, "matrix product dimensions");
        let mut c = Mat::new(self.rows, o.cols);
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                // SAFETY: the CPU supports the features the function is compiled for.
                unsafe { avx2::matmul(self, o, &mut c) };
                return c;
            }
        }
        matmul_kernel(self, o, &mut c);
        c
    }
}

impl Index<(usize, usize)> for Mat {
    type Output = f64;
    #[inline]
    fn index(&self, (i, j): (usize, usize)) -> &f64 {
        &self.a[i * self.cols + j]
    }
}

impl IndexMut<(usize, usize)> for Mat {
    #[inline]
    fn index_mut(&mut self, (i, j): (usize, usize)) -> &mut f64 {
        &mut self.a[i * self.cols + j]
    }
}

/// `a . b` with four partial sums (which the compiler vectorises, unlike one running
/// sum, whose order it must keep).
#[inline]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for q in 0..4 {
            acc[q] += x[q] * y[q];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// `row += s * x`.
#[inline(always)]
fn axpy(row: &mut [f64], s: f64, x: &[f64]) {
    for (r, v) in row.iter_mut().zip(x) {
        *r += s * v;
    }
}

/// `c = a b`: tiles of 4 rows x 8 columns of `c` kept in registers while `k` runs
/// (8 fused multiply-adds per 2 loads of `b`), the edges by rows.
#[inline(always)]
fn matmul_kernel(a: &Mat, b: &Mat, c: &mut Mat) {
    let (m, kk, n) = (a.rows, a.cols, b.cols);
    let (aa, ba) = (&a.a, &b.a);
    let mut i = 0;
    while i + 4 <= m {
        let mut j = 0;
        while j + 8 <= n {
            let mut acc = [[0.0f64; 8]; 4];
            for k in 0..kk {
                let bk: &[f64; 8] = ba[k * n + j..k * n + j + 8].try_into().expect("8");
                for (r, acc_r) in acc.iter_mut().enumerate() {
                    let s = aa[(i + r) * kk + k];
                    for q in 0..8 {
                        acc_r[q] += s * bk[q];
                    }
                }
            }
            for (r, acc_r) in acc.iter().enumerate() {
                c.a[(i + r) * n + j..(i + r) * n + j + 8].copy_from_slice(acc_r);
            }
            j += 8;
        }
        if j < n {
            for r in i..i + 4 {
                let ci = &mut c.a[r * n + j..(r + 1) * n];
                for k in 0..kk {
                    let s = aa[r * kk + k];
                    axpy(ci, s, &ba[k * n + j..(k + 1) * n]);
                }
            }
        }
        i += 4;
    }
    for r in i..m {
        let ci = &mut c.a[r * n..(r + 1) * n];
        for k in 0..kk {
            let s = aa[r * kk + k];
            if s != 0.0 {
                axpy(ci, s, &ba[k * n..(k + 1) * n]);
            }
        }
    }
}

/// `row -= sum_q s[q] x[q]` over four rows `x` at once (one load and store of `row`
/// per four fused multiply-adds).
#[inline(always)]
fn axpy4(row: &mut [f64], s: [f64; 4], x: [&[f64]; 4]) {
    let n = row.len();
    let (x0, x1, x2, x3) = (&x[0][..n], &x[1][..n], &x[2][..n], &x[3][..n]);
    for k in 0..n {
        row[k] -= s[0] * x0[k] + s[1] * x1[k] + s[2] * x2[k] + s[3] * x3[k];
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{axpy, Mat};
    use std::arch::x86_64::*;

    /// `c = a b` with 4 x 8 tiles of `c` in eight registers (the portable
    /// `matmul_kernel`, written with intrinsics).
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn matmul(a: &Mat, b: &Mat, c: &mut Mat) {
        let (m, kk, n) = (a.rows, a.cols, b.cols);
        let (pa, pb, pc) = (a.a.as_ptr(), b.a.as_ptr(), c.a.as_mut_ptr());
        let mut i = 0;
        while i + 4 <= m {
            let mut j = 0;
            while j + 8 <= n {
                let mut c00 = _mm256_setzero_pd();
                let mut c01 = _mm256_setzero_pd();
                let mut c10 = _mm256_setzero_pd();
                let mut c11 = _mm256_setzero_pd();
                let mut c20 = _mm256_setzero_pd();
                let mut c21 = _mm256_setzero_pd();
                let mut c30 = _mm256_setzero_pd();
                let mut c31 = _mm256_setzero_pd();
                for k in 0..kk {
                    // SAFETY: k < kk, j + 8 <= n, i + 4 <= m: all in bounds.
                    let b0 = _mm256_loadu_pd(pb.add(k * n + j));
                    let b1 = _mm256_loadu_pd(pb.add(k * n + j + 4));
                    let a0 = _mm256_broadcast_sd(&*pa.add(i * kk + k));
                    let a1 = _mm256_broadcast_sd(&*pa.add((i + 1) * kk + k));
                    let a2 = _mm256_broadcast_sd(&*pa.add((i + 2) * kk + k));
                    let a3 = _mm256_broadcast_sd(&*pa.add((i + 3) * kk + k));
                    c00 = _mm256_fmadd_pd(a0, b0, c00);
                    c01 = _mm256_fmadd_pd(a0, b1, c01);
                    c10 = _mm256_fmadd_pd(a1, b0, c10);
                    c11 = _mm256_fmadd_pd(a1, b1, c11);
                    c20 = _mm256_fmadd_pd(a2, b0, c20);
                    c21 = _mm256_fmadd_pd(a2, b1, c21);
                    c30 = _mm256_fmadd_pd(a3, b0, c30);
                    c31 = _mm256_fmadd_pd(a3, b1, c31);
                }
                _mm256_storeu_pd(pc.add(i * n + j), c00);
                _mm256_storeu_pd(pc.add(i * n + j + 4), c01);
                _mm256_storeu_pd(pc.add((i + 1) * n + j), c10);
                _mm256_storeu_pd(pc.add((i + 1) * n + j + 4), c11);
                _mm256_storeu_pd(pc.add((i + 2) * n + j), c20);
                _mm256_storeu_pd(pc.add((i + 2) * n + j + 4), c21);
                _mm256_storeu_pd(pc.add((i + 3) * n + j), c30);
                _mm256_storeu_pd(pc.add((i + 3) * n + j + 4), c31);
                j += 8;
            }
            if j + 4 <= n {
                // A 4 x 4 tile for four columns left.
                let mut c0 = _mm256_setzero_pd();
                let mut c1 = _mm256_setzero_pd();
                let mut c2 = _mm256_setzero_pd();
                let mut c3 = _mm256_setzero_pd();
                for k in 0..kk {
                    // SAFETY: k < kk, j + 4 <= n, i + 4 <= m: all in bounds.
                    let b0 = _mm256_loadu_pd(pb.add(k * n + j));
                    c0 = _mm256_fmadd_pd(_mm256_broadcast_sd(&*pa.add(i * kk + k)), b0, c0);
                    c1 = _mm256_fmadd_pd(_mm256_broadcast_sd(&*pa.add((i + 1) * kk + k)), b0, c1);
                    c2 = _mm256_fmadd_pd(_mm256_broadcast_sd(&*pa.add((i + 2) * kk + k)), b0, c2);
                    c3 = _mm256_fmadd_pd(_mm256_broadcast_sd(&*pa.add((i + 3) * kk + k)), b0, c3);
                }
                _mm256_storeu_pd(pc.add(i * n + j), c0);
                _mm256_storeu_pd(pc.add((i + 1) * n + j), c1);
                _mm256_storeu_pd(pc.add((i + 2) * n + j), c2);
                _mm256_storeu_pd(pc.add((i + 3) * n + j), c3);
                j += 4;
            }
            if j < n {
                for r in i..i + 4 {
                    let ci = &mut c.a[r * n + j..(r + 1) * n];
                    for k in 0..kk {
                        axpy(ci, a.a[r * kk + k], &b.a[k * n + j..(k + 1) * n]);
                    }
                }
            }
            i += 4;
        }
        for r in i..m {
            let ci = &mut c.a[r * n..(r + 1) * n];
            for k in 0..kk {
                axpy(ci, a.a[r * kk + k], &b.a[k * n..(k + 1) * n]);
            }
        }
    }
}

/// The LU factorisation with partial pivoting, in place (`piv[k]`: the row swapped
/// with row `k`).
#[inline(always)]
fn lu_kernel(h: &mut Mat, piv: &mut [usize]) {
    let n = h.rows;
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
        let inv = 1.0 / d;
        let (top, rest) = h.a.split_at_mut((k + 1) * n);
        let pivot_row = &top[k * n + k + 1..(k + 1) * n];
        let below = n - k - 1;
        // Four rows at a time against one pass over the pivot row.
        let mut i = 0;
        while i + 4 <= below {
            let (r0, tail) = rest[i * n..(i + 4) * n].split_at_mut(n);
            let (r1, tail) = tail.split_at_mut(n);
            let (r2, r3) = tail.split_at_mut(n);
            let l = [r0[k] * inv, r1[k] * inv, r2[k] * inv, r3[k] * inv];
            r0[k] = l[0];
            r1[k] = l[1];
            r2[k] = l[2];
            r3[k] = l[3];
            let (r0, r1, r2, r3) = (
                &mut r0[k + 1..],
                &mut r1[k + 1..],
                &mut r2[k + 1..],
                &mut r3[k + 1..],
            );
            for (j, &u) in pivot_row.iter().enumerate() {
                r0[j] -= l[0] * u;
                r1[j] -= l[1] * u;
                r2[j] -= l[2] * u;
                r3[j] -= l[3] * u;
            }
            i += 4;
        }
        for i in i..below {
            let row = &mut rest[i * n..(i + 1) * n];
            let l = row[k] * inv;
            row[k] = l;
            if l != 0.0 {
                axpy(&mut row[k + 1..], -l, pivot_row);
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn lu_avx2(h: &mut Mat, piv: &mut [usize]) {
    lu_kernel(h, piv)
}

/// The two triangular solves of [`Lu::right_solve`] on `b = W^T`, in place.
#[inline(always)]
fn triangular_kernel(lu: &Mat, b: &mut Mat) {
    let n = lu.rows;
    let nr = b.cols;
    // U^T z = w: forward, row j of b from rows i < j.
    for j in 0..n {
        let (done, rest) = b.a.split_at_mut(j * nr);
        let bj = &mut rest[..nr];
        let mut i = 0;
        while i + 4 <= j {
            let s = [
                lu.a[i * n + j],
                lu.a[(i + 1) * n + j],
                lu.a[(i + 2) * n + j],
                lu.a[(i + 3) * n + j],
            ];
            let x = [
                &done[i * nr..(i + 1) * nr],
                &done[(i + 1) * nr..(i + 2) * nr],
                &done[(i + 2) * nr..(i + 3) * nr],
                &done[(i + 3) * nr..(i + 4) * nr],
            ];
            axpy4(bj, s, x);
            i += 4;
        }
        for i in i..j {
            let u = lu.a[i * n + j];
            if u != 0.0 {
                axpy(bj, -u, &done[i * nr..(i + 1) * nr]);
            }
        }
        let d = pivot_inverse(lu.a[j * n + j]);
        bj.iter_mut().for_each(|v| *v *= d);
    }
    // L^T v = z: backward, row j of b from rows i > j.
    for j in (0..n).rev() {
        let (head, tail) = b.a.split_at_mut((j + 1) * nr);
        let bj = &mut head[j * nr..];
        let rows = n - j - 1;
        let mut t = 0;
        while t + 4 <= rows {
            let i = j + 1 + t;
            let s = [
                lu.a[i * n + j],
                lu.a[(i + 1) * n + j],
                lu.a[(i + 2) * n + j],
                lu.a[(i + 3) * n + j],
            ];
            let x = [
                &tail[t * nr..(t + 1) * nr],
                &tail[(t + 1) * nr..(t + 2) * nr],
                &tail[(t + 2) * nr..(t + 3) * nr],
                &tail[(t + 3) * nr..(t + 4) * nr],
            ];
            axpy4(bj, s, x);
            t += 4;
        }
        for t in t..rows {
            let l = lu.a[(j + 1 + t) * n + j];
            if l != 0.0 {
                axpy(bj, -l, &tail[t * nr..(t + 1) * nr]);
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn triangular_avx2(lu: &Mat, b: &mut Mat) {
    triangular_kernel(lu, b)
}

/// `1 / d`, or 0 for a zero pivot: a direction the system does not couple (in a
/// lossless layer without lobes, light that total internal reflection traps on both
/// faces, `H = I - R G` exactly 0 there), which nothing feeds; its component of a
/// solution is 0 instead of `0 / 0`.
#[inline(always)]
fn pivot_inverse(d: f64) -> f64 {
    if d == 0.0 {
        0.0
    } else {
        1.0 / d
    }
}

/// An LU factorisation `P H = L U` with partial pivoting (`L` unit lower, stored with
/// `U` in one matrix; `piv[k]` the row swapped with row `k` at step `k`; a zero pivot
/// solves to 0, see `pivot_inverse`).
#[derive(Debug, Clone)]
pub struct Lu {
    lu: Mat,
    piv: Vec<usize>,
}

impl Lu {
    /// Factorise the square matrix `h`.
    pub fn new(mut h: Mat) -> Lu {
        assert_eq!(h.rows, h.cols, "LU of a square matrix");
        let mut piv = vec![0; h.rows];
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                // SAFETY: the CPU supports the features the function is compiled for.
                unsafe { lu_avx2(&mut h, &mut piv) };
                return Lu { lu: h, piv };
            }
        }
        lu_kernel(&mut h, &mut piv);
        Lu { lu: h, piv }
    }

    /// `H^-1 b`, in place.
    pub fn solve(&self, b: &mut [f64]) {
        let n = self.lu.rows;
        for k in 0..n {
            b.swap(k, self.piv[k]);
        }
        for i in 0..n {
            let s = dot(&self.lu.row(i)[..i], &b[..i]);
            b[i] -= s;
        }
        for i in (0..n).rev() {
            let row = self.lu.row(i);
            let s = dot(&row[i + 1..], &b[i + 1..]);
            b[i] = if row[i] == 0.0 {
                0.0
            } else {
                (b[i] - s) / row[i]
            };
        }
    }

    /// `W H^-1`: each row `x` of the result solves `x H = w`, i.e. `H^T x^T = w^T`
    /// with `H^T = U^T L^T P`, solved for all rows at once on `W^T`.
    pub fn right_solve(&self, w: &Mat) -> Mat {
        let n = self.lu.rows;
        assert_eq!(w.cols, n, "right solve dimensions");
        let lu = &self.lu;
        let mut b = w.transpose(); // column r of b is row r of w
        let nr = b.cols; // right-hand sides
        #[cfg(target_arch = "x86_64")]
        let done = if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports the features the function is compiled for.
            unsafe { triangular_avx2(lu, &mut b) };
            true
        } else {
            false
        };
        #[cfg(not(target_arch = "x86_64"))]
        let done = false;
        if !done {
            triangular_kernel(lu, &mut b);
        }
        // x = P^T v: undo the swaps in reverse order.
        for k in (0..n).rev() {
            let p = self.piv[k];
            if p != k {
                for c in 0..nr {
                    b.a.swap(k * nr + c, p * nr + c);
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
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                m[(i, j)] = ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5;
            }
            m[(i, i)] += if i % 3 == 0 { 0.0 } else { 2.0 };
        }
        m
    }

    #[test]
    fn product_and_solves_agree_with_the_definitions() {
        for n in [1, 2, 7, 12, 20, 33] {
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
            // (W A^-1) A = W, for a square and a rectangular W
            for w in [b.clone(), Mat::new(3, n)] {
                let mut w = w;
                for i in 0..w.rows() {
                    for j in 0..n {
                        w[(i, j)] += (i * 7 + j) as f64 * 0.1;
                    }
                }
                let v = lu.right_solve(&w);
                let back = v.mul(&a);
                for i in 0..w.rows() {
                    for j in 0..n {
                        assert!((back[(i, j)] - w[(i, j)]).abs() < 1e-9);
                    }
                }
            }
        }
    }

    #[test]
    fn a_mode_nothing_feeds_solves_to_zero() {
        // Cells 2 and 5 are decoupled and singular (a trapped mode): H is 0 on their
        // rows and columns, and so is every right-hand side there.
        for n in [6, 9, 20] {
            let mut h = test_matrix(n, 3);
            for k in [2, 5] {
                for j in 0..n {
                    h[(k, j)] = 0.0;
                    h[(j, k)] = 0.0;
                }
            }
            let lu = Lu::new(h.clone());
            let mut b: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
            b[2] = 0.0;
            b[5] = 0.0;
            let mut x = b.clone();
            lu.solve(&mut x);
            assert!(x.iter().all(|v| v.is_finite()) && x[2] == 0.0 && x[5] == 0.0);
            let hx = h.apply(&x);
            for (u, v) in hx.iter().zip(&b) {
                assert!((u - v).abs() < 1e-10, "{u} vs {v}");
            }
            let mut w = test_matrix(n, 4);
            for r in 0..n {
                w[(r, 2)] = 0.0;
                w[(r, 5)] = 0.0;
            }
            let y = lu.right_solve(&w);
            let yh = y.mul(&h);
            for r in 0..n {
                assert!(y[(r, 2)] == 0.0 && y[(r, 5)] == 0.0);
                for c in 0..n {
                    assert!((yh[(r, c)] - w[(r, c)]).abs() < 1e-10);
                }
            }
        }
    }
}
