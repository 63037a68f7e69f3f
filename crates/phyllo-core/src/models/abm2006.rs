//! `abmb` and `abmu`: the stack builders of the authors' later bifacial and unifacial
//! models for 400-2500 nm (Baranoski 2006, with the sieve and detour effects of
//! Baranoski & Eng 2007).
//!
//! Spec 2.2, read from the authors' reference program. Per wavelength `lambda`:
//!
//! ```text
//! eta_c, eta_m, eta_a = rcH, rmH, raH at index floor((lambda - 400) / 5)
//! a = SAC_chl (rho_chla + rho_chlb) + SAC_car rho_car + SAC_prot rho_prot
//!   + SAC_cell rho_cell + SAC_cell rho_lignin + a_water          (1/cm)
//! t_m = mesophyll_fraction * thickness                            (cm)
//! ```
//!
//! with the specific absorption coefficients in cm^2/g and the concentrations in g/cm^3
//! of mesophyll (lignin uses the cellulose curve). Every curve is looked up
//! piecewise-constant, as the reference does. ABM-B has six interfaces and one
//! absorbing mesophyll of thickness `t_m` below interface 2; ABM-U has six interfaces
//! and a mesophyll split by an air gap at a depth `p ~ U(0,1)` drawn once per ray
//! (`p t_m` below interface 2, `(1 - p) t_m` below interface 4). The sieve and detour
//! effects (on by default) make the survival of one crossing `exp(-a t / cos(mu))`.
//!
//! Every cell of the two tables is used as written: a refraction is perturbed by its
//! `*_T` lobe whenever that is set, as in the reference program's final revision (spec
//! 2.2), whose results for the two sample files are in
//! `data/npsg/reference-outputs/` and are what the tests compare every estimator with.
//!
//! Parameters (leaf files with `model = "abmb"` or `"abmu"`): [`PARAMETERS`] (keys,
//! units and ranges), and `sieve` (sieve and detour effects, default true).
//!
//! The reference program's JSON sample files are read by [`Abm2006::from_sample_json`].

use crate::data;
use crate::error::{Error, Result};
use crate::models::parameters::Parameter;
use crate::stack::{Absorbing, Interface, Layer, Split, Stack};
use serde::{Deserialize, Serialize};

/// Which of the two models.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// ABM-B: bifacial (palisade and spongy mesophyll), six interfaces.
    Bifacial,
    /// ABM-U: unifacial (undifferentiated mesophyll split by an air gap).
    Unifacial,
}

impl Kind {
    /// The model name as written in leaf files.
    pub fn model(self) -> &'static str {
        match self {
            Kind::Bifacial => "abmb",
            Kind::Unifacial => "abmu",
        }
    }
}

fn yes() -> bool {
    true
}

/// The numeric parameters of `abmb` and `abmu` (`palisade_cell_caps` is ABM-B's
/// only) and the ranges on which the models are tested: leaves from 10 um to 1 cm
/// thick; concentrations in the mesophyll up to those of a dry leaf's tissue; lobe
/// exponents up to 1000 (perfectly specular for any purpose beyond).
pub const PARAMETERS: [Parameter; 12] = [
    Parameter::new("thickness_m", "whole-leaf thickness", "m", 1e-5, 1e-2),
    Parameter::new(
        "mesophyll_fraction",
        "the mesophyll's share of the thickness",
        "-",
        0.01,
        1.0,
    ),
    Parameter::new(
        "chlorophyll_a_g_cm3",
        "chlorophyll a in the mesophyll",
        "g/cm^3",
        0.0,
        0.1,
    ),
    Parameter::new(
        "chlorophyll_b_g_cm3",
        "chlorophyll b in the mesophyll",
        "g/cm^3",
        0.0,
        0.1,
    ),
    Parameter::new(
        "carotenoids_g_cm3",
        "carotenoids in the mesophyll",
        "g/cm^3",
        0.0,
        0.05,
    ),
    Parameter::new(
        "protein_g_cm3",
        "protein in the mesophyll",
        "g/cm^3",
        0.0,
        1.0,
    ),
    Parameter::new(
        "cellulose_g_cm3",
        "cellulose in the mesophyll",
        "g/cm^3",
        0.0,
        1.0,
    ),
    Parameter::new(
        "lignin_g_cm3",
        "lignin in the mesophyll (absorbs with cellulose's curve)",
        "g/cm^3",
        0.0,
        1.0,
    ),
    Parameter::new(
        "cuticle_undulations",
        "aspect ratio of the cuticle undulations d_cu (a lobe exponent)",
        "-",
        0.0,
        1000.0,
    ),
    Parameter::new(
        "epidermis_cell_caps",
        "aspect ratio of the epidermis cell caps d_ep (a lobe exponent)",
        "-",
        0.0,
        1000.0,
    ),
    Parameter::new(
        "palisade_cell_caps",
        "aspect ratio of the palisade cell caps d_pa (a lobe exponent; abmb only)",
        "-",
        0.0,
        1000.0,
    ),
    Parameter::new(
        "spongy_cell_caps",
        "aspect ratio of the spongy cell caps d_sp (a lobe exponent)",
        "-",
        0.0,
        1000.0,
    ),
];

/// [`PARAMETERS`] without the palisade: those of `abmu`.
pub const UNIFACIAL_PARAMETERS: [Parameter; 11] = [
    PARAMETERS[0],
    PARAMETERS[1],
    PARAMETERS[2],
    PARAMETERS[3],
    PARAMETERS[4],
    PARAMETERS[5],
    PARAMETERS[6],
    PARAMETERS[7],
    PARAMETERS[8],
    PARAMETERS[9],
    PARAMETERS[11],
];

/// Parameters of ABM-B and ABM-U (spec 2.2), with units in the names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Abm2006 {
    /// Whole-leaf thickness, m, `> 0`.
    pub thickness_m: f64,
    /// Fraction of the thickness that is mesophyll, `t_m = fraction * thickness`, in
    /// `(0, 1]`.
    pub mesophyll_fraction: f64,
    /// Chlorophyll a concentration in the mesophyll, g/cm^3, `>= 0`.
    pub chlorophyll_a_g_cm3: f64,
    /// Chlorophyll b concentration, g/cm^3, `>= 0`.
    pub chlorophyll_b_g_cm3: f64,
    /// Carotenoid concentration, g/cm^3, `>= 0`.
    pub carotenoids_g_cm3: f64,
    /// Protein concentration, g/cm^3, `>= 0`.
    pub protein_g_cm3: f64,
    /// Cellulose concentration, g/cm^3, `>= 0`.
    pub cellulose_g_cm3: f64,
    /// Lignin concentration, g/cm^3, `>= 0` (absorbs with the cellulose curve).
    pub lignin_g_cm3: f64,
    /// Aspect ratio of the cuticle undulations `d_cu`, a lobe exponent, `>= 0`.
    pub cuticle_undulations: f64,
    /// Aspect ratio of the epidermis cell caps `d_ep`, a lobe exponent, `>= 0`.
    pub epidermis_cell_caps: f64,
    /// Aspect ratio of the palisade cell caps `d_pa`, a lobe exponent, `>= 0`; ABM-B
    /// only (required there, refused for ABM-U, which has no palisade).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub palisade_cell_caps: Option<f64>,
    /// Aspect ratio of the spongy cell caps `d_sp`, a lobe exponent, `>= 0`.
    pub spongy_cell_caps: f64,
    /// Sieve and detour effects (spec 2.2): survival `exp(-a t / cos(mu))` instead of
    /// `exp(-a t / mu)`. Default true, as in the reference.
    #[serde(default = "yes")]
    pub sieve: bool,
}

/// A sample file of the reference program, with its key names (lengths in m,
/// concentrations in g/cm^3). `linginConcentration` is spelled so in the files.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "camelCase")]
struct ReferenceSample {
    whole_leaf_thickness: f64,
    cuticle_undulations_aspect_ratio: f64,
    epidermis_cell_caps_aspect_ratio: f64,
    spongy_cell_caps_aspect_ratio: f64,
    #[serde(default)]
    palisade_cell_caps_aspect_ratio: Option<f64>,
    lingin_concentration: f64,
    protein_concentration: f64,
    cellulose_concentration: f64,
    chlorophyll_a_concentration: f64,
    chlorophyll_b_concentration: f64,
    carotenoid_concentration: f64,
    mesophyll_fraction: f64,
    /// Older sample files say which model they are for; checked against the model.
    #[serde(default)]
    bifacial: Option<bool>,
}

impl Abm2006 {
    /// The reference's sample `lopex_0141_0142.json`: a maize (corn) leaf, the ABM-U
    /// test case (spec 2.2).
    pub fn corn_0141() -> Self {
        Abm2006 {
            thickness_m: 2.04e-4,
            mesophyll_fraction: 0.8,
            chlorophyll_a_g_cm3: 0.002895146,
            chlorophyll_b_g_cm3: 0.00079866,
            carotenoids_g_cm3: 0.000658895,
            protein_g_cm3: 0.05308714,
            cellulose_g_cm3: 0.0,
            lignin_g_cm3: 0.059245619,
            cuticle_undulations: 10.0,
            epidermis_cell_caps: 5.0,
            palisade_cell_caps: None,
            spongy_cell_caps: 5.0,
            sieve: true,
        }
    }

    /// The reference's sample `lopex_0219_0220.json`: a soybean leaf, the ABM-B test
    /// case (spec 2.2).
    pub fn soybean_0219() -> Self {
        Abm2006 {
            thickness_m: 1.66e-4,
            mesophyll_fraction: 0.5,
            chlorophyll_a_g_cm3: 0.0039775,
            chlorophyll_b_g_cm3: 0.0011613,
            carotenoids_g_cm3: 0.0011323,
            protein_g_cm3: 0.0787059,
            cellulose_g_cm3: 0.0377565,
            lignin_g_cm3: 0.0107441,
            cuticle_undulations: 5.0,
            epidermis_cell_caps: 5.0,
            palisade_cell_caps: Some(1.0),
            spongy_cell_caps: 5.0,
            sieve: true,
        }
    }

    /// Read one of the reference program's JSON sample files (its key names, as they
    /// are) for the model `kind`; `source` names the text in messages. For ABM-U the
    /// file's `palisadeCellCapsAspectRatio` is ignored (the model has no palisade).
    /// The sieve effect is on, as in the reference by default.
    pub fn from_sample_json(text: &str, kind: Kind, source: &str) -> Result<Abm2006> {
        let mut de = serde_json::Deserializer::from_str(text);
        let s: ReferenceSample = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let path = e.path().to_string();
            let given = serde_json::from_str::<serde_json::Value>(text)
                .ok()
                .and_then(|v| v.get(&path).map(|x| x.to_string()));
            super::reader_error(source, &path, given, &e.inner().to_string())
        })?;
        if let Some(b) = s.bifacial {
            if b != (kind == Kind::Bifacial) {
                return Err(Error::invalid(
                    "bifacial",
                    b,
                    &format!(
                        "{} for model {} (the sample file is for the other model)",
                        kind == Kind::Bifacial,
                        kind.model()
                    ),
                ));
            }
        }
        let palisade = match kind {
            Kind::Bifacial => Some(s.palisade_cell_caps_aspect_ratio.ok_or_else(|| {
                Error::parse(format!(
                    "{source}: missing key `palisadeCellCapsAspectRatio` (ABM-B needs the \
                     palisade cell caps' aspect ratio, >= 0)"
                ))
            })?),
            Kind::Unifacial => None,
        };
        let p = Abm2006 {
            thickness_m: s.whole_leaf_thickness,
            mesophyll_fraction: s.mesophyll_fraction,
            chlorophyll_a_g_cm3: s.chlorophyll_a_concentration,
            chlorophyll_b_g_cm3: s.chlorophyll_b_concentration,
            carotenoids_g_cm3: s.carotenoid_concentration,
            protein_g_cm3: s.protein_concentration,
            cellulose_g_cm3: s.cellulose_concentration,
            lignin_g_cm3: s.lingin_concentration,
            cuticle_undulations: s.cuticle_undulations_aspect_ratio,
            epidermis_cell_caps: s.epidermis_cell_caps_aspect_ratio,
            palisade_cell_caps: palisade,
            spongy_cell_caps: s.spongy_cell_caps_aspect_ratio,
            sieve: true,
        };
        // Name a bad value by the file's key, not the leaf-file key it maps to.
        p.validate(kind).map_err(|e| match e {
            Error::InvalidParameter {
                field,
                value,
                allowed,
            } => Error::parse(format!(
                "{source}: {}",
                Error::invalid(sample_key(&field), value, &allowed)
            )),
            e => e,
        })?;
        Ok(p)
    }

    /// Check every parameter for the model `kind` against [`PARAMETERS`].
    pub fn validate(&self, kind: Kind) -> Result<()> {
        let [thickness, fraction, chl_a, chl_b, car, prot, cell, lig, cu, ep, pa, sp] = PARAMETERS;
        thickness.check(self.thickness_m)?;
        fraction.check(self.mesophyll_fraction)?;
        chl_a.check(self.chlorophyll_a_g_cm3)?;
        chl_b.check(self.chlorophyll_b_g_cm3)?;
        car.check(self.carotenoids_g_cm3)?;
        prot.check(self.protein_g_cm3)?;
        cell.check(self.cellulose_g_cm3)?;
        lig.check(self.lignin_g_cm3)?;
        cu.check(self.cuticle_undulations)?;
        ep.check(self.epidermis_cell_caps)?;
        sp.check(self.spongy_cell_caps)?;
        match (kind, self.palisade_cell_caps) {
            (Kind::Bifacial, Some(d)) => {
                pa.check(d)?;
            }
            (Kind::Bifacial, None) => {
                return Err(Error::parse(format!(
                    "missing field `palisade_cell_caps` (ABM-B needs the palisade cell caps' \
                     aspect ratio, a lobe exponent, {})",
                    pa.allowed()
                )))
            }
            (Kind::Unifacial, Some(d)) => {
                return Err(Error::invalid(
                    "palisade_cell_caps",
                    d,
                    "no value for abmu: the unifacial model has no palisade; remove the key \
                     (or use model abmb)",
                ))
            }
            (Kind::Unifacial, None) => {}
        }
        Ok(())
    }

    /// The wavelength range of the data, nm (400-2500).
    pub fn wavelength_range_nm(&self) -> (f64, f64) {
        let c = data::chlorophyll_ab();
        (c.start_nm, c.end_nm())
    }

    /// The default grid: the data's own, 400-2500 nm every 5 nm (421 wavelengths).
    pub fn default_wavelengths_nm(&self) -> Vec<f64> {
        let c = data::chlorophyll_ab();
        (0..c.values.len())
            .map(|i| c.start_nm + c.step_nm * i as f64)
            .collect()
    }

    /// Thickness of the mesophyll `t_m = fraction * thickness`, cm.
    pub fn mesophyll_thickness_cm(&self) -> f64 {
        self.mesophyll_fraction * self.thickness_m * 100.0
    }

    /// The mesophyll's absorption coefficient `a(lambda)`, 1/cm (spec 2.2): the sum of
    /// specific absorption coefficient (cm^2/g) times concentration (g/cm^3) over
    /// chlorophyll a+b, carotenoids, protein, cellulose and lignin (cellulose's curve),
    /// plus water's coefficient, each looked up piecewise-constant.
    pub fn absorption_per_cm(&self, wavelength_nm: f64) -> Result<f64> {
        let w = wavelength_nm;
        let chl = data::chlorophyll_ab().piecewise(w)?;
        let car = data::carotenoids().piecewise(w)?;
        let prot = data::protein().piecewise(w)?;
        let cell = data::cellulose().piecewise(w)?;
        let water = data::water().piecewise(w)?;
        Ok(chl * (self.chlorophyll_a_g_cm3 + self.chlorophyll_b_g_cm3)
            + car * self.carotenoids_g_cm3
            + prot * self.protein_g_cm3
            + cell * self.cellulose_g_cm3
            + cell * self.lignin_g_cm3
            + water)
    }

    /// The refractive indices `(eta_c, eta_m, eta_a)` at `wavelength_nm`: epicuticular
    /// wax, wet mesophyll wall, antidermal wall (piecewise-constant look-up).
    pub fn indices(&self, wavelength_nm: f64) -> Result<(f64, f64, f64)> {
        Ok((
            data::eta_cuticle().piecewise(wavelength_nm)?,
            data::eta_mesophyll().piecewise(wavelength_nm)?,
            data::eta_antidermal().piecewise(wavelength_nm)?,
        ))
    }

    /// The stack of `kind` at one wavelength: the table of spec 2.2
    /// ([`Abm2006::table`]).
    pub fn stack(&self, wavelength_nm: f64, kind: Kind) -> Result<Stack> {
        self.validate(kind)?;
        self.stack_validated(wavelength_nm, kind)
    }

    /// [`Self::stack`] of parameters already validated (a leaf's stacks at many
    /// wavelengths check its parameters once).
    pub(super) fn stack_validated(&self, wavelength_nm: f64, kind: Kind) -> Result<Stack> {
        let (interfaces, layers) = self.table_validated(wavelength_nm, kind)?;
        Stack::new(interfaces, layers)
    }

    /// The interfaces and layers of `kind` at one wavelength exactly as the tables of
    /// spec 2.2 give them.
    pub fn table(&self, wavelength_nm: f64, kind: Kind) -> Result<(Vec<Interface>, Vec<Layer>)> {
        self.validate(kind)?;
        self.table_validated(wavelength_nm, kind)
    }

    /// [`Self::table`] of parameters already validated.
    pub(super) fn table_validated(
        &self,
        wavelength_nm: f64,
        kind: Kind,
    ) -> Result<(Vec<Interface>, Vec<Layer>)> {
        let (eta_c, eta_m, eta_a) = self.indices(wavelength_nm)?;
        let a = self.absorption_per_cm(wavelength_nm)?;
        let t_m = self.mesophyll_thickness_cm();
        let mesophyll = |split| {
            Layer::Absorbing(Absorbing {
                thickness_cm: t_m,
                absorption_per_cm: a,
                split,
                sieve: self.sieve,
            })
        };
        let cu = Some(self.cuticle_undulations);
        let ep = Some(self.epidermis_cell_caps);
        let sp = Some(self.spongy_cell_caps);
        let i = |n_above, n_below, down_r, down_t, up_r, up_t| Interface {
            n_above,
            n_below,
            down_r,
            down_t,
            up_r,
            up_t,
        };
        let (interfaces, layers) = match kind {
            Kind::Bifacial => {
                let pa = Some(self.palisade_cell_caps.expect("validated"));
                (
                    vec![
                        // k, interface: n_above, n_below, down_R, down_T, up_R, up_T
                        // 1, air / adaxial epidermis
                        i(1.0, eta_c, cu, ep, ep, None),
                        // 2, adaxial epidermis / mesophyll (palisade)
                        i(eta_c, eta_m, ep, pa, pa, ep),
                        // 3, mesophyll / air (spongy air spaces)
                        i(eta_m, 1.0, pa, sp, sp, pa),
                        // 4, air / antidermal wall
                        i(1.0, eta_a, None, None, None, None),
                        // 5, antidermal wall / abaxial epidermis
                        i(eta_a, eta_c, None, ep, ep, None),
                        // 6, abaxial epidermis / air
                        i(eta_c, 1.0, ep, None, cu, ep),
                    ],
                    vec![
                        Layer::Clear,
                        mesophyll(Split::None),
                        Layer::Clear,
                        Layer::Clear,
                        Layer::Clear,
                    ],
                )
            }
            Kind::Unifacial => (
                vec![
                    // 1, air / adaxial epidermis
                    i(1.0, eta_c, cu, ep, ep, None),
                    // 2, adaxial epidermis / mesophyll
                    i(eta_c, eta_m, ep, sp, sp, ep),
                    // 3, mesophyll / air gap
                    i(eta_m, 1.0, sp, sp, sp, sp),
                    // 4, air gap / mesophyll
                    i(1.0, eta_m, sp, sp, sp, sp),
                    // 5, mesophyll / abaxial epidermis
                    i(eta_m, eta_c, sp, ep, ep, sp),
                    // 6, abaxial epidermis / air
                    i(eta_c, 1.0, sp, None, cu, sp),
                ],
                vec![
                    Layer::Clear,
                    mesophyll(Split::Upper),
                    Layer::Clear,
                    mesophyll(Split::Lower),
                    Layer::Clear,
                ],
            ),
        };
        Ok((interfaces, layers))
    }
}

/// The key of a reference sample file that holds the leaf-file parameter `field`.
fn sample_key(field: &str) -> &str {
    match field {
        "thickness_m" => "wholeLeafThickness",
        "mesophyll_fraction" => "mesophyllFraction",
        "chlorophyll_a_g_cm3" => "chlorophyllAConcentration",
        "chlorophyll_b_g_cm3" => "chlorophyllBConcentration",
        "carotenoids_g_cm3" => "carotenoidConcentration",
        "protein_g_cm3" => "proteinConcentration",
        "cellulose_g_cm3" => "celluloseConcentration",
        "lignin_g_cm3" => "linginConcentration",
        "cuticle_undulations" => "cuticleUndulationsAspectRatio",
        "epidermis_cell_caps" => "epidermisCellCapsAspectRatio",
        "palisade_cell_caps" => "palisadeCellCapsAspectRatio",
        "spongy_cell_caps" => "spongyCellCapsAspectRatio",
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mesophyll_thickness_is_in_centimetres() {
        let corn = Abm2006::corn_0141();
        assert!((corn.mesophyll_thickness_cm() - 0.8 * 2.04e-2).abs() < 1e-15);
    }

    #[test]
    fn water_alone_absorbs_with_its_own_coefficient() {
        let mut leaf = Abm2006::corn_0141();
        leaf.chlorophyll_a_g_cm3 = 0.0;
        leaf.chlorophyll_b_g_cm3 = 0.0;
        leaf.carotenoids_g_cm3 = 0.0;
        leaf.protein_g_cm3 = 0.0;
        leaf.lignin_g_cm3 = 0.0;
        let a = leaf.absorption_per_cm(1450.0).unwrap();
        assert_eq!(a, data::water().piecewise(1450.0).unwrap());
    }
}
