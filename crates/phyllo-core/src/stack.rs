//! The data-driven interface stack that every model builds and the walk runs over.
//!
//! Spec section 1: K planar interfaces numbered from the top; each has the refractive
//! indices on its two sides and four lobe exponents (one per direction of arrival and
//! outcome), and the layer between interfaces k and k+1 may absorb. Nothing here knows
//! which model built the stack.

use crate::error::{check_range, Error, Result};
use crate::lobe::Lobe;
use serde::Serialize;

/// One planar interface (spec 1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Interface {
    /// Refractive index above the interface.
    pub n_above: f64,
    /// Refractive index below the interface.
    pub n_below: f64,
    /// Lobe exponent for a ray arriving going down and reflecting; `None` = no perturbation.
    pub down_r: Option<f64>,
    /// Arriving going down and refracting (transmitted).
    pub down_t: Option<f64>,
    /// Arriving going up and reflecting.
    pub up_r: Option<f64>,
    /// Arriving going up and refracting.
    pub up_t: Option<f64>,
}

/// Which part of a layer split at a random depth `p ~ U(0,1)` (drawn once per ray)
/// an absorbing layer is; ABM-U uses it (spec 2.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// The whole thickness.
    None,
    /// Thickness `p * t`.
    Upper,
    /// Thickness `(1 - p) * t`.
    Lower,
}

/// An absorbing layer: Beer's law over the slant path (spec 1.1 step 1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Absorbing {
    /// Thickness `t` in cm (before any random split).
    pub thickness_cm: f64,
    /// Absorption coefficient `a(lambda)` in 1/cm at the stack's wavelength.
    pub absorption_per_cm: f64,
    /// Random split of the thickness (ABM-U); `Split::None` otherwise.
    pub split: Split,
    /// Sieve and detour effects (spec 2.2): the slant factor is `1/cos(mu)` instead of
    /// `1/mu`.
    pub sieve: bool,
}

/// The layer between two interfaces.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Layer {
    /// No absorption.
    Clear,
    /// Absorbing, see [`Absorbing`].
    Absorbing(Absorbing),
}

/// The precomputed view of one interface from one side of arrival.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Face {
    pub n1: f64,
    pub n2: f64,
    /// `n1 / n2`, all Fresnel and Snell need.
    pub eta: f64,
    pub lobe_r: Option<Lobe>,
    pub lobe_t: Option<Lobe>,
}

/// A validated stack: K interfaces and the K-1 layers between them.
#[derive(Debug, Clone, Serialize)]
pub struct Stack {
    interfaces: Vec<Interface>,
    layers: Vec<Layer>,
    #[serde(skip)]
    pub(crate) down: Vec<Face>,
    #[serde(skip)]
    pub(crate) up: Vec<Face>,
    #[serde(skip)]
    pub(crate) has_split: bool,
}

fn check_exponent(field: impl Fn() -> String, e: Option<f64>) -> Result<Option<Lobe>> {
    match e {
        None => Ok(None),
        Some(e) => Ok(Some(Lobe::new(check_lazily(
            field,
            e,
            0.0,
            true,
            f64::INFINITY,
        )?))),
    }
}

/// [`check_range`] (its upper bound exclusive) with the field's name made only for
/// the error: stacks are built per wavelength and leaf, millions of times in a table.
fn check_lazily(
    field: impl Fn() -> String,
    value: f64,
    lo: f64,
    lo_inclusive: bool,
    hi: f64,
) -> Result<f64> {
    check_range("", value, lo, lo_inclusive, hi, false)
        .or_else(|_| check_range(&field(), value, lo, lo_inclusive, hi, false))
}

impl Stack {
    /// Validate and precompute a stack. `layers[k]` lies between `interfaces[k]` and
    /// `interfaces[k+1]`, so there must be one layer fewer than interfaces.
    pub fn new(interfaces: Vec<Interface>, layers: Vec<Layer>) -> Result<Stack> {
        if interfaces.is_empty() {
            return Err(Error::invalid(
                "stack.interfaces",
                0,
                "at least one interface",
            ));
        }
        if layers.len() + 1 != interfaces.len() {
            return Err(Error::invalid(
                "stack.layers",
                layers.len(),
                "exactly one layer fewer than interfaces",
            ));
        }
        let mut down = Vec::with_capacity(interfaces.len());
        let mut up = Vec::with_capacity(interfaces.len());
        for (k, i) in interfaces.iter().enumerate() {
            let f = |name: &'static str| move || format!("stack.interface[{}].{name}", k + 1);
            check_lazily(f("n_above"), i.n_above, 1.0, true, f64::INFINITY)?;
            check_lazily(f("n_below"), i.n_below, 1.0, true, f64::INFINITY)?;
            down.push(Face {
                n1: i.n_above,
                n2: i.n_below,
                eta: i.n_above / i.n_below,
                lobe_r: check_exponent(f("down_r"), i.down_r)?,
                lobe_t: check_exponent(f("down_t"), i.down_t)?,
            });
            up.push(Face {
                n1: i.n_below,
                n2: i.n_above,
                eta: i.n_below / i.n_above,
                lobe_r: check_exponent(f("up_r"), i.up_r)?,
                lobe_t: check_exponent(f("up_t"), i.up_t)?,
            });
        }
        let mut has_split = false;
        for (k, l) in layers.iter().enumerate() {
            if let Layer::Absorbing(a) = l {
                let f = |name: &'static str| move || format!("stack.layer[{}].{name}", k + 1);
                check_lazily(f("thickness_cm"), a.thickness_cm, 0.0, false, f64::INFINITY)?;
                check_lazily(
                    f("absorption_per_cm"),
                    a.absorption_per_cm,
                    0.0,
                    true,
                    f64::INFINITY,
                )?;
                has_split |= a.split != Split::None;
            }
        }
        Ok(Stack {
            interfaces,
            layers,
            down,
            up,
            has_split,
        })
    }

    /// The interfaces, top to bottom.
    pub fn interfaces(&self) -> &[Interface] {
        &self.interfaces
    }

    /// The layers between consecutive interfaces.
    pub fn layers(&self) -> &[Layer] {
        &self.layers
    }

    /// Number of interfaces K.
    pub fn len(&self) -> usize {
        self.interfaces.len()
    }

    /// Never true: a stack has at least one interface.
    pub fn is_empty(&self) -> bool {
        self.interfaces.is_empty()
    }

    /// True when `other` has the same interfaces and layers as `self` apart from the
    /// absorption coefficients: the walk's geometry is then the same (spec 4.2).
    pub fn same_geometry(&self, other: &Stack) -> bool {
        self.interfaces == other.interfaces
            && self.layers.len() == other.layers.len()
            && self
                .layers
                .iter()
                .zip(&other.layers)
                .all(|(a, b)| match (a, b) {
                    (Layer::Clear, Layer::Clear) => true,
                    (Layer::Absorbing(x), Layer::Absorbing(y)) => {
                        x.thickness_cm == y.thickness_cm && x.split == y.split && x.sieve == y.sieve
                    }
                    _ => false,
                })
    }

    /// The absorption coefficient shared by every absorbing layer (1/cm), `Some(0)` if
    /// there is none, `None` if the layers differ (more than one absorbing medium).
    pub fn medium_absorption_per_cm(&self) -> Option<f64> {
        let mut a = None;
        for l in &self.layers {
            if let Layer::Absorbing(x) = l {
                match a {
                    None => a = Some(x.absorption_per_cm),
                    Some(v) if v == x.absorption_per_cm => {}
                    Some(_) => return None,
                }
            }
        }
        Some(a.unwrap_or(0.0))
    }

    /// The same stack with every absorbing layer's coefficient replaced by `a(layer)`.
    pub fn with_absorption(&self, a: impl Fn(usize, &Absorbing) -> f64) -> Result<Stack> {
        let layers = self
            .layers
            .iter()
            .enumerate()
            .map(|(k, l)| match l {
                Layer::Clear => Layer::Clear,
                Layer::Absorbing(x) => Layer::Absorbing(Absorbing {
                    absorption_per_cm: a(k, x),
                    ..x.clone()
                }),
            })
            .collect();
        Stack::new(self.interfaces.clone(), layers)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iface(n_above: f64, n_below: f64) -> Interface {
        Interface {
            n_above,
            n_below,
            down_r: None,
            down_t: None,
            up_r: None,
            up_t: None,
        }
    }

    #[test]
    fn rejects_indices_below_one_and_negative_exponents() {
        let e = Stack::new(vec![iface(0.9, 1.5)], vec![]).unwrap_err();
        assert!(e.to_string().contains("n_above"), "{e}");
        let mut i = iface(1.0, 1.5);
        i.down_r = Some(-1.0);
        let e = Stack::new(vec![i], vec![]).unwrap_err();
        assert!(e.to_string().contains("down_r"), "{e}");
        let e = Stack::new(vec![iface(1.0, 1.5)], vec![Layer::Clear]).unwrap_err();
        assert!(e.to_string().contains("layers"), "{e}");
    }

    #[test]
    fn rejects_nonpositive_thickness() {
        let l = Layer::Absorbing(Absorbing {
            thickness_cm: 0.0,
            absorption_per_cm: 1.0,
            split: Split::None,
            sieve: false,
        });
        let e = Stack::new(vec![iface(1.0, 1.5), iface(1.5, 1.0)], vec![l]).unwrap_err();
        assert!(e.to_string().contains("thickness_cm"), "{e}");
    }
}
