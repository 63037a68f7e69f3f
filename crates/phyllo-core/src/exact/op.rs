//! Transfer operators between two grids: where the mass of each source cell goes,
//! stored as what they are (diagonal for an unperturbed reflection, sparse for an
//! unperturbed refraction, dense once a lobe spreads the light) and applied to vectors
//! and matrices without forming the dense form.

use super::dense::Mat;

/// A transfer operator between two grids: where the mass of each source cell goes.
#[derive(Debug, Clone)]
pub enum Op {
    /// Diagonal (an unperturbed reflection).
    Diag(Vec<f64>),
    /// Sparse, `rows x cols` with entries `(row, column, value)` (an unperturbed
    /// refraction).
    Sparse(usize, usize, Vec<(usize, usize, f64)>),
    /// Dense (anything perturbed by a lobe).
    Dense(Mat),
}

impl Op {
    /// Rows (destination cells).
    pub fn rows(&self) -> usize {
        match self {
            Op::Diag(d) => d.len(),
            Op::Sparse(r, _, _) => *r,
            Op::Dense(m) => m.rows(),
        }
    }

    /// `y = Op x`.
    pub fn apply(&self, x: &[f64]) -> Vec<f64> {
        match self {
            Op::Diag(d) => d.iter().zip(x).map(|(a, b)| a * b).collect(),
            Op::Sparse(rows, _, t) => {
                let mut y = vec![0.0; *rows];
                for &(i, j, v) in t {
                    y[i] += v * x[j];
                }
                y
            }
            Op::Dense(m) => m.apply(x),
        }
    }

    /// `Op M`.
    pub fn mul(&self, m: &Mat) -> Mat {
        match self {
            Op::Diag(d) => {
                let mut c = m.clone();
                c.scale_rows(d);
                c
            }
            Op::Sparse(rows, _, t) => {
                let mut c = Mat::new(*rows, m.cols());
                for &(i, j, v) in t {
                    let src = m.row(j).to_vec();
                    c.row_mut(i)
                        .iter_mut()
                        .zip(&src)
                        .for_each(|(a, b)| *a += v * b);
                }
                c
            }
            Op::Dense(a) => a.mul(m),
        }
    }

    /// `M Op`.
    pub fn mul_left(&self, m: &Mat) -> Mat {
        match self {
            Op::Diag(d) => {
                let mut c = m.clone();
                c.scale_columns(d);
                c
            }
            Op::Sparse(_, cols, t) => {
                let mut c = Mat::new(m.rows(), *cols);
                for r in 0..m.rows() {
                    let (src, dst) = (m.row(r), c.row_mut(r));
                    for &(i, j, v) in t {
                        dst[j] += src[i] * v;
                    }
                }
                c
            }
            Op::Dense(a) => m.mul(a),
        }
    }

    /// `m += Op`.
    pub fn add_to(&self, m: &mut Mat) {
        match self {
            Op::Dense(a) => m.add(a),
            Op::Diag(d) => {
                for (i, v) in d.iter().enumerate() {
                    m[(i, i)] += *v;
                }
            }
            Op::Sparse(_, _, t) => {
                for &(i, j, v) in t {
                    m[(i, j)] += v;
                }
            }
        }
    }

    /// The operator as a dense matrix.
    pub fn to_dense(&self) -> Mat {
        match self {
            Op::Dense(a) => a.clone(),
            Op::Diag(d) => {
                let mut m = Mat::zeros(d.len());
                for (i, v) in d.iter().enumerate() {
                    m[(i, i)] = *v;
                }
                m
            }
            Op::Sparse(rows, cols, t) => {
                let mut m = Mat::new(*rows, *cols);
                for &(i, j, v) in t {
                    m[(i, j)] += v;
                }
                m
            }
        }
    }
}
