//! The optical data compiled into phyllo: specific absorption coefficients and
//! refractive indices, with their provenance in `crates/phyllo-core/data/README.md`.

use crate::error::{Error, Result};
use std::sync::OnceLock;

/// A curve sampled on a regular wavelength grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Name for messages, e.g. `"chlorophyll a+b (NPSG)"`.
    pub name: &'static str,
    /// First wavelength, nm.
    pub start_nm: f64,
    /// Grid step, nm.
    pub step_nm: f64,
    /// One value per grid point.
    pub values: Vec<f64>,
}

impl Curve {
    /// Last wavelength of the grid, nm.
    pub fn end_nm(&self) -> f64 {
        self.start_nm + self.step_nm * (self.values.len() - 1) as f64
    }

    /// An error unless `wavelength_nm` lies in the curve's range.
    pub fn check(&self, wavelength_nm: f64) -> Result<()> {
        if wavelength_nm.is_finite()
            && wavelength_nm >= self.start_nm
            && wavelength_nm <= self.end_nm()
        {
            Ok(())
        } else {
            Err(Error::invalid(
                "wavelength_nm",
                wavelength_nm,
                &format!(
                    "{} to {} nm (the range of the {} data)",
                    self.start_nm,
                    self.end_nm(),
                    self.name
                ),
            ))
        }
    }

    /// Linear interpolation between grid points (spec 2.1).
    pub fn linear(&self, wavelength_nm: f64) -> Result<f64> {
        self.check(wavelength_nm)?;
        let x = (wavelength_nm - self.start_nm) / self.step_nm;
        let i = (x.floor() as usize).min(self.values.len() - 1);
        if i + 1 >= self.values.len() {
            return Ok(self.values[i]);
        }
        let f = x - i as f64;
        Ok(self.values[i] * (1.0 - f) + self.values[i + 1] * f)
    }

    /// The reference program's piecewise-constant look-up,
    /// `index = floor((lambda - start) / step)` (spec 2.2).
    pub fn piecewise(&self, wavelength_nm: f64) -> Result<f64> {
        self.check(wavelength_nm)?;
        let x = (wavelength_nm - self.start_nm) / self.step_nm;
        // Guard against 404.9999999 from a decimal grid: snap within 1e-9 of a point.
        let i = (x + 1e-9).floor() as usize;
        Ok(self.values[i.min(self.values.len() - 1)])
    }
}

fn parse_column(name: &'static str, text: &str) -> Curve {
    let values: Vec<f64> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(|l| l.parse::<f64>().expect("embedded NPSG data is numeric"))
        .collect();
    assert_eq!(values.len(), 421, "{name}: 421 values 400..2500 nm");
    Curve {
        name,
        start_nm: 400.0,
        step_nm: 5.0,
        values,
    }
}

macro_rules! npsg_curve {
    ($fn:ident, $file:literal, $name:literal, $doc:literal) => {
        #[doc = $doc]
        pub fn $fn() -> &'static Curve {
            static C: OnceLock<Curve> = OnceLock::new();
            C.get_or_init(|| parse_column($name, include_str!(concat!("../data/npsg/", $file))))
        }
    };
}

npsg_curve!(
    chlorophyll_ab,
    "chloAB-DFA-400-2500.txt",
    "chlorophyll a+b (NPSG)",
    "Chlorophyll a+b specific absorption coefficient, cm^2/g (NPSG)."
);
npsg_curve!(
    carotenoids,
    "caro-PAS-400-2500.txt",
    "carotenoids (NPSG)",
    "Carotenoid specific absorption coefficient, cm^2/g (NPSG)."
);
npsg_curve!(
    protein,
    "protein400-2500.txt",
    "protein (NPSG)",
    "Protein specific absorption coefficient, cm^2/g (NPSG)."
);
npsg_curve!(
    cellulose,
    "cellulose400-2500.txt",
    "cellulose (NPSG)",
    "Cellulose (and lignin) specific absorption coefficient, cm^2/g (NPSG)."
);
npsg_curve!(
    water,
    "sacwH400-2500.txt",
    "water (NPSG)",
    "Absorption coefficient of water, 1/cm (NPSG)."
);
npsg_curve!(
    eta_cuticle,
    "rcH400-2500.txt",
    "cuticle refractive index (NPSG)",
    "Refractive index of the epicuticular wax (NPSG)."
);
npsg_curve!(
    eta_mesophyll,
    "rmH400-2500.txt",
    "mesophyll refractive index (NPSG)",
    "Refractive index of the wet mesophyll cell wall (NPSG)."
);
npsg_curve!(
    eta_antidermal,
    "raH400-2500.txt",
    "antidermal refractive index (NPSG)",
    "Refractive index of the antidermal cell wall (NPSG)."
);

/// PROSPECT-PRO chlorophyll a+b specific absorption coefficient `SAC_CHL`, cm^2/ug
/// (Feret et al. 2021; equal to PROSPECT-D's).
pub fn prospect_chlorophyll() -> &'static Curve {
    static C: OnceLock<Curve> = OnceLock::new();
    C.get_or_init(|| {
        let text = include_str!("../data/prospect/dataSpec_PRO.txt");
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split('\t').collect();
        let col = header.iter().position(|h| h.trim() == "SAC_CHL").unwrap();
        let values: Vec<f64> = lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| l.split('\t').nth(col).unwrap().trim().parse().unwrap())
            .collect();
        Curve {
            name: "chlorophyll a+b (PROSPECT)",
            start_nm: 400.0,
            step_nm: 1.0,
            values,
        }
    })
}

/// LOPEX93 samples 0141 (reflectance) and 0142 (transmittance), a maize leaf, adaxial
/// side toward the light at 8 degrees in an integrating sphere, 400-2500 nm at 1 nm
/// (Hosgood et al. 1995): the measured target of the ABM-U test case `corn-0141`.
pub fn lopex_0141_0142() -> &'static crate::measured::MeasuredSpectrum {
    static M: OnceLock<crate::measured::MeasuredSpectrum> = OnceLock::new();
    M.get_or_init(|| {
        crate::measured::MeasuredSpectrum::parse(
            "LOPEX93 0141 (R) / 0142 (T), maize",
            include_str!("../data/lopex/lopex93_0141_0142_RT.csv"),
        )
        .expect("the shipped LOPEX file parses")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chlorophyll_check_values() {
        let c = chlorophyll_ab();
        assert_eq!(c.linear(400.0).unwrap(), 7.34e4);
        assert_eq!(c.linear(550.0).unwrap(), 1.18e4);
        assert_eq!(c.end_nm(), 2500.0);
        let mid = c.linear(402.5).unwrap();
        assert!((mid - 0.5 * (7.34e4 + 6.77e4)).abs() < 1e-9);
        assert_eq!(c.piecewise(404.0).unwrap(), 7.34e4);
        assert_eq!(c.piecewise(405.0).unwrap(), 6.77e4);
    }

    #[test]
    fn every_curve_loads_with_421_points() {
        for c in [
            chlorophyll_ab(),
            carotenoids(),
            protein(),
            cellulose(),
            water(),
            eta_cuticle(),
            eta_mesophyll(),
            eta_antidermal(),
        ] {
            assert_eq!(c.values.len(), 421);
            assert!(c.values.iter().all(|v| v.is_finite() && *v >= 0.0));
        }
        let p = prospect_chlorophyll();
        assert_eq!(p.values.len(), 2101);
        assert_eq!(p.end_nm(), 2500.0);
        assert!((p.linear(400.0).unwrap() - 6.48815e-2).abs() < 1e-12);
    }

    #[test]
    fn lopex_0141_0142_covers_400_to_2500_at_1_nm() {
        let m = lopex_0141_0142();
        assert_eq!(m.wavelength_nm.len(), 2101);
        assert_eq!(m.at(400.0).unwrap(), (0.0485, 0.0003));
        assert_eq!(m.at(2500.0).unwrap(), (0.0395, 0.0353));
        assert!(m.provenance.contains("0141"));
    }

    #[test]
    fn out_of_range_wavelength_is_an_error() {
        let e = chlorophyll_ab().linear(2500.5).unwrap_err().to_string();
        assert!(e.contains("wavelength_nm") && e.contains("2500.5"), "{e}");
        assert!(chlorophyll_ab().linear(f64::NAN).is_err());
    }
}
