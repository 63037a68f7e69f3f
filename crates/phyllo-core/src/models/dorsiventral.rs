//! `dorsiventral`: phyllo's own two-face leaf model, an extension of ABM-B (not one
//! of the authors' models; `abmb` itself is unchanged).
//!
//! ABM-B keeps every absorber in the palisade, the layer below interface 2, so light
//! entering through the abaxial face crosses the abaxial epidermis, the antidermal wall
//! and the spongy air spaces, all clear, and much of it is sent back before it meets a
//! pigment: the reference models' abaxial reflectance is flat at 0.21-0.28 over
//! 400-700 nm where measured abaxial faces show 0.06-0.18 with chlorophyll's shape
//! (spec 2.3). Real spongy cells hold a third to a half of a leaf's chlorophyll, and
//! water and dry matter. Two-face leaf models share each absorber between the palisade
//! and the spongy tissue: QSPECT (Ma et al. 2007), the dorsiventral leaf model DLM
//! (Stuckens et al. 2009), MADLM (Ran et al. 2024, with each face's own surface).
//!
//! This model is the ABM-B stack (spec 2.2) with the layer below interface 4 (the
//! antidermal wall, standing for the spongy tissue) absorbing, and (docs/models.rst,
//! "dorsiventral"):
//!
//! ```text
//! a_pig(lambda)  = SAC_chl (rho_chla + rho_chlb) + SAC_car rho_car
//! a_rest(lambda) = SAC_prot rho_prot + SAC_cell (rho_cell + rho_lignin) + a_water
//! palisade (below interface 2): t_m, a = f_pig a_pig + f_w a_rest
//! spongy   (below interface 4): t_m, a = (1 - f_pig) a_pig + (1 - f_w) a_rest
//! ```
//!
//! with `t_m = mesophyll_fraction * thickness`, `f_pig` the palisade's share of the
//! pigments and `f_w` its share of water and dry matter. The leaf's contents per area
//! are those of the ABM-B leaf with the same keys (the shares only place them). A
//! ray's survival depends on a layer only through its optical depth `a t`, so giving
//! both layers the thickness `t_m` is the same as any split of `t_m` between them.
//! The abaxial face may have its own surface: `abaxial_cuticle_undulations` and
//! `abaxial_epidermis_cell_caps` (the lobes of interfaces 5 and 6; each defaults to
//! its adaxial value). With both shares 1 and the abaxial lobes left out the stack is
//! ABM-B's with an absorbing layer of zero coefficient below interface 4, which every
//! walk crosses without a draw: the same numbers as `abmb`.

use crate::data;
use crate::error::Result;
use crate::models::abm2006::{self, Abm2006, Kind};
use crate::models::parameters::Parameter;
use crate::stack::{Absorbing, Interface, Layer, Stack};
use serde::{Deserialize, Serialize};

fn yes() -> bool {
    true
}

/// The numeric parameters of `dorsiventral`: ABM-B's ([`abm2006::PARAMETERS`]), the
/// palisade's shares of the absorbers, and the abaxial face's own lobes.
pub const PARAMETERS: [Parameter; 16] = [
    abm2006::PARAMETERS[0],
    abm2006::PARAMETERS[1],
    abm2006::PARAMETERS[2],
    abm2006::PARAMETERS[3],
    abm2006::PARAMETERS[4],
    abm2006::PARAMETERS[5],
    abm2006::PARAMETERS[6],
    abm2006::PARAMETERS[7],
    abm2006::PARAMETERS[8],
    abm2006::PARAMETERS[9],
    Parameter::new(
        "palisade_cell_caps",
        "aspect ratio of the palisade cell caps d_pa (a lobe exponent)",
        "-",
        0.0,
        1000.0,
    ),
    abm2006::PARAMETERS[11],
    Parameter::new(
        "palisade_pigment_fraction",
        "the palisade's share of the chlorophylls and carotenoids (the rest is in the \
         spongy tissue)",
        "-",
        0.0,
        1.0,
    ),
    Parameter::new(
        "palisade_water_fraction",
        "the palisade's share of the water and the dry matter (protein, cellulose, \
         lignin; the rest is in the spongy tissue)",
        "-",
        0.0,
        1.0,
    ),
    Parameter::new(
        "abaxial_cuticle_undulations",
        "aspect ratio of the abaxial cuticle's undulations (a lobe exponent; default: \
         cuticle_undulations)",
        "-",
        0.0,
        1000.0,
    )
    .optional(),
    Parameter::new(
        "abaxial_epidermis_cell_caps",
        "aspect ratio of the abaxial epidermis cell caps (a lobe exponent; default: \
         epidermis_cell_caps)",
        "-",
        0.0,
        1000.0,
    )
    .optional(),
];

/// Parameters of the dorsiventral model, with units in the names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dorsiventral {
    /// Whole-leaf thickness, m.
    pub thickness_m: f64,
    /// Fraction of the thickness that is mesophyll, `t_m = fraction * thickness`.
    pub mesophyll_fraction: f64,
    /// Chlorophyll a in the mesophyll (both tissues together), g/cm^3 of `t_m`.
    pub chlorophyll_a_g_cm3: f64,
    /// Chlorophyll b, g/cm^3.
    pub chlorophyll_b_g_cm3: f64,
    /// Carotenoids, g/cm^3.
    pub carotenoids_g_cm3: f64,
    /// Protein, g/cm^3.
    pub protein_g_cm3: f64,
    /// Cellulose, g/cm^3.
    pub cellulose_g_cm3: f64,
    /// Lignin, g/cm^3 (absorbs with the cellulose curve).
    pub lignin_g_cm3: f64,
    /// Aspect ratio of the (adaxial) cuticle undulations `d_cu`, a lobe exponent.
    pub cuticle_undulations: f64,
    /// Aspect ratio of the (adaxial) epidermis cell caps `d_ep`, a lobe exponent.
    pub epidermis_cell_caps: f64,
    /// Aspect ratio of the palisade cell caps `d_pa`, a lobe exponent.
    pub palisade_cell_caps: f64,
    /// Aspect ratio of the spongy cell caps `d_sp`, a lobe exponent.
    pub spongy_cell_caps: f64,
    /// The palisade's share of the chlorophylls and carotenoids, `[0, 1]`.
    pub palisade_pigment_fraction: f64,
    /// The palisade's share of water, protein, cellulose and lignin, `[0, 1]`.
    pub palisade_water_fraction: f64,
    /// The abaxial cuticle's undulations (default `cuticle_undulations`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub abaxial_cuticle_undulations: Option<f64>,
    /// The abaxial epidermis cell caps (default `epidermis_cell_caps`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub abaxial_epidermis_cell_caps: Option<f64>,
    /// Sieve and detour effects, as in ABM-B (default true).
    #[serde(default = "yes")]
    pub sieve: bool,
}

impl Dorsiventral {
    /// The ABM-B leaf `base` with the palisade's shares `pigment` and `water`, the
    /// abaxial face like the adaxial one.
    pub fn from_abmb(base: &Abm2006, pigment: f64, water: f64) -> Dorsiventral {
        Dorsiventral {
            thickness_m: base.thickness_m,
            mesophyll_fraction: base.mesophyll_fraction,
            chlorophyll_a_g_cm3: base.chlorophyll_a_g_cm3,
            chlorophyll_b_g_cm3: base.chlorophyll_b_g_cm3,
            carotenoids_g_cm3: base.carotenoids_g_cm3,
            protein_g_cm3: base.protein_g_cm3,
            cellulose_g_cm3: base.cellulose_g_cm3,
            lignin_g_cm3: base.lignin_g_cm3,
            cuticle_undulations: base.cuticle_undulations,
            epidermis_cell_caps: base.epidermis_cell_caps,
            palisade_cell_caps: base.palisade_cell_caps.unwrap_or(base.spongy_cell_caps),
            spongy_cell_caps: base.spongy_cell_caps,
            palisade_pigment_fraction: pigment,
            palisade_water_fraction: water,
            abaxial_cuticle_undulations: None,
            abaxial_epidermis_cell_caps: None,
            sieve: base.sieve,
        }
    }

    /// The soybean leaf of the reference program (`soybean-0219`) with 70% of every
    /// absorber in the palisade (spec 2.3's middle column): the start of fits.
    pub fn soybean_0219() -> Dorsiventral {
        Dorsiventral::from_abmb(&Abm2006::soybean_0219(), 0.7, 0.7)
    }

    /// The ABM-B leaf with the same keys (every absorber in its one mesophyll).
    pub fn abmb(&self) -> Abm2006 {
        Abm2006 {
            thickness_m: self.thickness_m,
            mesophyll_fraction: self.mesophyll_fraction,
            chlorophyll_a_g_cm3: self.chlorophyll_a_g_cm3,
            chlorophyll_b_g_cm3: self.chlorophyll_b_g_cm3,
            carotenoids_g_cm3: self.carotenoids_g_cm3,
            protein_g_cm3: self.protein_g_cm3,
            cellulose_g_cm3: self.cellulose_g_cm3,
            lignin_g_cm3: self.lignin_g_cm3,
            cuticle_undulations: self.cuticle_undulations,
            epidermis_cell_caps: self.epidermis_cell_caps,
            palisade_cell_caps: Some(self.palisade_cell_caps),
            spongy_cell_caps: self.spongy_cell_caps,
            sieve: self.sieve,
        }
    }

    /// Check every parameter against [`PARAMETERS`].
    pub fn validate(&self) -> Result<()> {
        self.abmb().validate(Kind::Bifacial)?;
        let [.., pig, water, cu_ab, ep_ab] = PARAMETERS;
        pig.check(self.palisade_pigment_fraction)?;
        water.check(self.palisade_water_fraction)?;
        if let Some(x) = self.abaxial_cuticle_undulations {
            cu_ab.check(x)?;
        }
        if let Some(x) = self.abaxial_epidermis_cell_caps {
            ep_ab.check(x)?;
        }
        Ok(())
    }

    /// The wavelength range of the data, nm (400-2500).
    pub fn wavelength_range_nm(&self) -> (f64, f64) {
        self.abmb().wavelength_range_nm()
    }

    /// The default grid: 400-2500 nm every 5 nm.
    pub fn default_wavelengths_nm(&self) -> Vec<f64> {
        self.abmb().default_wavelengths_nm()
    }

    /// The palisade's and the spongy tissue's absorption coefficients at
    /// `wavelength_nm`, 1/cm, each over the thickness `t_m` (see the module
    /// documentation); looked up piecewise-constant as ABM-B's. With both shares 1 the
    /// palisade's is ABM-B's mesophyll's to the bit (the same terms, the same order).
    pub fn absorption_per_cm(&self, wavelength_nm: f64) -> Result<(f64, f64)> {
        let w = wavelength_nm;
        let chl = data::chlorophyll_ab().piecewise(w)?;
        let car = data::carotenoids().piecewise(w)?;
        let prot = data::protein().piecewise(w)?;
        let cell = data::cellulose().piecewise(w)?;
        let water = data::water().piecewise(w)?;
        let tissue = |fp: f64, fw: f64| {
            chl * ((self.chlorophyll_a_g_cm3 + self.chlorophyll_b_g_cm3) * fp)
                + car * (self.carotenoids_g_cm3 * fp)
                + prot * (self.protein_g_cm3 * fw)
                + cell * (self.cellulose_g_cm3 * fw)
                + cell * (self.lignin_g_cm3 * fw)
                + water * fw
        };
        let (fp, fw) = (self.palisade_pigment_fraction, self.palisade_water_fraction);
        Ok((tissue(fp, fw), tissue(1.0 - fp, 1.0 - fw)))
    }

    /// The stack at one wavelength (the table of the module documentation).
    pub fn stack(&self, wavelength_nm: f64) -> Result<Stack> {
        self.validate()?;
        self.stack_validated(wavelength_nm)
    }

    /// [`Self::stack`] of parameters already validated.
    pub(super) fn stack_validated(&self, wavelength_nm: f64) -> Result<Stack> {
        let (interfaces, layers) = self.table_validated(wavelength_nm)?;
        Stack::new(interfaces, layers)
    }

    /// The interfaces and layers at one wavelength.
    pub fn table(&self, wavelength_nm: f64) -> Result<(Vec<Interface>, Vec<Layer>)> {
        self.validate()?;
        self.table_validated(wavelength_nm)
    }

    /// ABM-B's table (spec 2.2) with the palisade's share in its mesophyll, the
    /// rest in the layer below interface 4, and the abaxial lobes at interfaces 5
    /// and 6.
    fn table_validated(&self, wavelength_nm: f64) -> Result<(Vec<Interface>, Vec<Layer>)> {
        let (mut interfaces, mut layers) =
            self.abmb().table_validated(wavelength_nm, Kind::Bifacial)?;
        let (a_pal, a_spo) = self.absorption_per_cm(wavelength_nm)?;
        let Layer::Absorbing(palisade) = &mut layers[1] else {
            unreachable!("ABM-B's mesophyll, below interface 2, absorbs")
        };
        palisade.absorption_per_cm = a_pal;
        layers[3] = Layer::Absorbing(Absorbing {
            absorption_per_cm: a_spo,
            ..palisade.clone()
        });
        let cu_ab = self
            .abaxial_cuticle_undulations
            .unwrap_or(self.cuticle_undulations);
        let ep_ab = self
            .abaxial_epidermis_cell_caps
            .unwrap_or(self.epidermis_cell_caps);
        // 5, spongy tissue / abaxial epidermis: down_T, up_R
        interfaces[4].down_t = Some(ep_ab);
        interfaces[4].up_r = Some(ep_ab);
        // 6, abaxial epidermis / air: down_R, up_R, up_T
        interfaces[5].down_r = Some(ep_ab);
        interfaces[5].up_r = Some(cu_ab);
        interfaces[5].up_t = Some(ep_ab);
        Ok((interfaces, layers))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_in_the_palisade_is_abmb_with_a_zero_coefficient_below_interface_4() {
        let base = Abm2006::soybean_0219();
        let leaf = Dorsiventral::from_abmb(&base, 1.0, 1.0);
        for w in [400.0, 552.0, 1450.0, 2500.0] {
            let (i, l) = leaf.table(w).unwrap();
            let (bi, bl) = base.table(w, Kind::Bifacial).unwrap();
            assert_eq!(i, bi);
            assert_eq!(l[..3], bl[..3]);
            assert_eq!(l[4], bl[4]);
            match &l[3] {
                Layer::Absorbing(a) => assert_eq!(a.absorption_per_cm, 0.0),
                Layer::Clear => panic!("the spongy layer is absorbing"),
            }
        }
    }

    #[test]
    fn the_shares_keep_the_contents_per_area() {
        let leaf = Dorsiventral::soybean_0219();
        for w in [450.0, 680.0, 1450.0] {
            let (p, s) = leaf.absorption_per_cm(w).unwrap();
            let whole = leaf.abmb().absorption_per_cm(w).unwrap();
            assert!(((p + s) - whole).abs() <= 1e-12 * whole, "{w}");
        }
    }
}
