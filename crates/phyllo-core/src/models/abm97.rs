//! `abm97` and `abm97-reduced`: the stack builders of Baranoski & Rokne (1997).
//!
//! Spec 2.1 (paper section 3, Table 1, Fig. 2). Four interfaces: air / adaxial
//! epidermis, mesophyll / air, air / antidermal wall, abaxial epidermis / air; the
//! layer below interface 1 is the pigmented mesophyll. The reduced model keeps
//! interfaces 1 and 2 only (paper section 5).

use crate::data;
use crate::error::{Error, Result};
use crate::models::parameters::Parameter;
use crate::stack::{Absorbing, Interface, Layer, Split, Stack};
use serde::{Deserialize, Serialize};

/// The model's wavelengths, nm: the paper's range (its Figs. 3-7 and Table 1's
/// pigments; the model has no water, dry matter or near-infrared data of its own).
/// Spectra, BDFs, fits and tables of an `abm97` leaf outside it are refused.
pub const RANGE_NM: (f64, f64) = (400.0, 700.0);

/// Which chlorophyll specific absorption curve to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ChlorophyllSac {
    /// The ABM family's own curve, `chloAB-DFA-400-2500.txt` (cm^2/g).
    #[default]
    Npsg,
    /// PROSPECT-PRO `SAC_CHL` (cm^2/ug).
    Prospect,
}

/// The numeric parameters of `abm97` (and `abm97-reduced`, all but `eta_a`) and the ranges on which the model is tested. Refractive indices of plant
/// cell walls and waxes lie near 1.4-1.6; lobe exponents beyond 1000 are perfectly
/// specular for any purpose; chlorophyll contents of leaves reach about 100 ug/cm^2;
/// a mesophyll from 1 um to 1 cm.
pub const PARAMETERS: [Parameter; 7] = [
    Parameter::new(
        "eta_c",
        "refractive index of the cutinised epidermis wall",
        "-",
        1.0,
        3.0,
    ),
    Parameter::new(
        "ob",
        "oblateness of the epidermal cells a_r / a_3 (a lobe exponent)",
        "-",
        0.0,
        1000.0,
    ),
    Parameter::new(
        "eta_m",
        "refractive index of the mesophyll cell wall",
        "-",
        1.0,
        3.0,
    ),
    Parameter::new(
        "chlorophyll_ug_cm2",
        "chlorophyll a+b per leaf area",
        "ug/cm^2",
        0.0,
        300.0,
    ),
    Parameter::new(
        "mesophyll_thickness_cm",
        "thickness of the pigmented mesophyll",
        "cm",
        1e-4,
        1.0,
    ),
    Parameter::new(
        "carotenoids_ug_cm2",
        "carotenoids per leaf area (NPSG curve)",
        "ug/cm^2",
        0.0,
        100.0,
    )
    .optional(),
    Parameter::new(
        "eta_a",
        "refractive index of the antidermal wall (abm97 only)",
        "-",
        1.0,
        3.0,
    ),
];

/// Parameters of the 1997 model (paper Table 1), with units in the names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Abm97 {
    /// Refractive index of the cutinised epidermis wall (states 1 and 4), `>= 1`.
    pub eta_c: f64,
    /// Oblateness of the epidermal cells `a_r / a_3`, used as a lobe exponent, `>= 0`.
    pub ob: f64,
    /// Refractive index of the mesophyll cell wall (state 2), `>= 1`.
    pub eta_m: f64,
    /// Chlorophyll a+b content per leaf area, ug/cm^2 (as LOPEX reports it), `>= 0`.
    pub chlorophyll_ug_cm2: f64,
    /// Thickness of the pigmented mesophyll `t_m`, cm, `> 0`.
    pub mesophyll_thickness_cm: f64,
    /// Refractive index of the antidermal wall (state 3), `>= 1`; unused (and
    /// optional) in `abm97-reduced`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eta_a: Option<f64>,
    /// Carotenoid content per leaf area, ug/cm^2 (NPSG curve), `>= 0`; default 0.
    #[serde(default)]
    pub carotenoids_ug_cm2: f64,
    /// Chlorophyll curve: `"npsg"` (default) or `"prospect"`.
    #[serde(default)]
    pub chlorophyll_sac: ChlorophyllSac,
}

impl Abm97 {
    /// Paper Table 1: the soybean leaf.
    pub fn soybean_1997() -> Self {
        Abm97 {
            eta_c: 1.6,
            ob: 5.0,
            eta_m: 1.41,
            chlorophyll_ug_cm2: 43.62,
            mesophyll_thickness_cm: 0.0072,
            eta_a: Some(1.42),
            carotenoids_ug_cm2: 0.0,
            chlorophyll_sac: ChlorophyllSac::Npsg,
        }
    }

    /// Check every parameter against [`PARAMETERS`]; `reduced` allows a missing
    /// `eta_a`.
    pub fn validate(&self, reduced: bool) -> Result<()> {
        let [eta_c, ob, eta_m, chl, t_m, car, eta_a] = PARAMETERS;
        eta_c.check(self.eta_c)?;
        ob.check(self.ob)?;
        eta_m.check(self.eta_m)?;
        chl.check(self.chlorophyll_ug_cm2)?;
        t_m.check(self.mesophyll_thickness_cm)?;
        car.check(self.carotenoids_ug_cm2)?;
        match self.eta_a {
            Some(a) if reduced => {
                return Err(Error::invalid(
                    "eta_a",
                    crate::error::number(a),
                    "no value for abm97-reduced: it has no antidermal wall (interfaces 1 and 2 \
                     only); remove the key (or use model abm97)",
                ))
            }
            Some(a) => {
                eta_a.check(a)?;
            }
            None if !reduced => {
                return Err(Error::parse(format!(
                    "missing field `eta_a` (the antidermal wall's refractive index, {})",
                    eta_a.allowed()
                )))
            }
            None => {}
        }
        Ok(())
    }

    /// The wavelength range of the model, nm: the paper's visible range
    /// ([`RANGE_NM`]) within its chlorophyll curve's.
    pub fn wavelength_range_nm(&self) -> (f64, f64) {
        let c = self.chlorophyll_curve();
        (c.start_nm.max(RANGE_NM.0), c.end_nm().min(RANGE_NM.1))
    }

    /// `Ok` for a wavelength in [`Self::wavelength_range_nm`], else the one-line
    /// error naming the model's range.
    pub fn check_wavelength(&self, wavelength_nm: f64) -> Result<()> {
        let (lo, hi) = self.wavelength_range_nm();
        if wavelength_nm.is_finite() && (lo..=hi).contains(&wavelength_nm) {
            return Ok(());
        }
        Err(Error::invalid(
            "wavelength_nm",
            wavelength_nm,
            &format!(
                "{lo} to {hi} nm, the abm97 model's range; abmb and abmu cover 400 to \
                 2500 nm"
            ),
        ))
    }

    fn chlorophyll_curve(&self) -> &'static data::Curve {
        match self.chlorophyll_sac {
            ChlorophyllSac::Npsg => data::chlorophyll_ab(),
            ChlorophyllSac::Prospect => data::prospect_chlorophyll(),
        }
    }

    /// The mesophyll's absorption coefficient `a(lambda)`, 1/cm (spec 2.1):
    /// `a = sum_i A_i rho_i` with `rho = c * 1e-6 / t_m` for a content `c` in ug/cm^2
    /// and `A` in cm^2/g (NPSG); PROSPECT's `SAC_CHL` is in cm^2/ug, so `rho = c / t_m`.
    pub fn absorption_per_cm(&self, wavelength_nm: f64) -> Result<f64> {
        let chl = self.chlorophyll_curve().linear(wavelength_nm)?;
        let chl_per_g = match self.chlorophyll_sac {
            ChlorophyllSac::Npsg => chl,
            ChlorophyllSac::Prospect => chl * 1e6,
        };
        let car = if self.carotenoids_ug_cm2 > 0.0 {
            data::carotenoids().linear(wavelength_nm)?
        } else {
            0.0
        };
        let areal_g_cm2 =
            chl_per_g * self.chlorophyll_ug_cm2 * 1e-6 + car * self.carotenoids_ug_cm2 * 1e-6;
        Ok(areal_g_cm2 / self.mesophyll_thickness_cm)
    }

    /// The stack at one wavelength (spec 2.1 table); `reduced` keeps interfaces 1-2.
    pub fn stack(&self, wavelength_nm: f64, reduced: bool) -> Result<Stack> {
        self.validate(reduced)?;
        self.stack_validated(wavelength_nm, reduced)
    }

    /// [`Self::stack`] of parameters already validated (a leaf's stacks at many
    /// wavelengths check its parameters once).
    pub(super) fn stack_validated(&self, wavelength_nm: f64, reduced: bool) -> Result<Stack> {
        self.check_wavelength(wavelength_nm)?;
        let ob = Some(self.ob);
        let diffuse = Some(1.0);
        let mesophyll = Layer::Absorbing(Absorbing {
            thickness_cm: self.mesophyll_thickness_cm,
            absorption_per_cm: self.absorption_per_cm(wavelength_nm)?,
            split: Split::None,
            sieve: false,
        });
        let mut interfaces = vec![
            Interface {
                n_above: 1.0,
                n_below: self.eta_c,
                down_r: ob,
                down_t: diffuse,
                up_r: diffuse,
                up_t: None,
            },
            Interface {
                n_above: self.eta_m,
                n_below: 1.0,
                down_r: diffuse,
                down_t: diffuse,
                up_r: diffuse,
                up_t: diffuse,
            },
        ];
        let mut layers = vec![mesophyll];
        if !reduced {
            let eta_a = self.eta_a.expect("validated");
            interfaces.push(Interface {
                n_above: 1.0,
                n_below: eta_a,
                down_r: None,
                down_t: ob,
                up_r: ob,
                up_t: None,
            });
            interfaces.push(Interface {
                n_above: self.eta_c,
                n_below: 1.0,
                down_r: ob,
                down_t: None,
                up_r: ob,
                up_t: ob,
            });
            layers.push(Layer::Clear);
            layers.push(Layer::Clear);
        }
        Stack::new(interfaces, layers)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn optical_depth_is_independent_of_thickness() {
        let mut leaf = Abm97::soybean_1997();
        let d1 = leaf.absorption_per_cm(550.0).unwrap() * leaf.mesophyll_thickness_cm;
        leaf.mesophyll_thickness_cm *= 3.0;
        let d2 = leaf.absorption_per_cm(550.0).unwrap() * leaf.mesophyll_thickness_cm;
        assert!((d1 - d2).abs() < 1e-12);
        assert!((d1 - 1.18e4 * 43.62e-6).abs() < 1e-12);
    }

    #[test]
    fn prospect_curve_is_in_per_microgram() {
        let mut leaf = Abm97::soybean_1997();
        leaf.chlorophyll_sac = ChlorophyllSac::Prospect;
        let depth = leaf.absorption_per_cm(550.0).unwrap() * leaf.mesophyll_thickness_cm;
        let sac = data::prospect_chlorophyll().linear(550.0).unwrap();
        assert!((depth - sac * 43.62).abs() < 1e-12);
    }

    #[test]
    fn reduced_stack_has_two_interfaces() {
        let leaf = Abm97::soybean_1997();
        assert_eq!(leaf.stack(550.0, false).unwrap().len(), 4);
        let reduced = Abm97 {
            eta_a: None,
            ..leaf.clone()
        };
        assert_eq!(reduced.stack(550.0, true).unwrap().len(), 2);
        // The reduced model has no antidermal wall: its index is refused, not ignored.
        let e = leaf.stack(550.0, true).unwrap_err().to_string();
        assert!(e.contains("eta_a") && e.contains("abm97-reduced"), "{e}");
    }
}
