//! Measured leaf spectra shipped with phyllo, for comparison with the model (the
//! paper's Fig. 5). Provenance: the first line of each file in
//! `crates/phyllo-core/data/lopex/` and `crates/phyllo-core/data/README.md`.

use crate::error::{Error, Result};
use std::sync::OnceLock;

/// A measured spectrum: reflectance and transmittance on a wavelength grid.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredSpectrum {
    /// Short name, e.g. `"LOPEX93 soybean 0116"`.
    pub name: &'static str,
    /// Where the numbers come from (the file's first comment line, without `# `).
    pub provenance: String,
    /// Wavelengths, nm, increasing.
    pub wavelength_nm: Vec<f64>,
    /// Directional-hemispherical reflectance (adaxial side, 8 degrees, integrating
    /// sphere).
    pub reflectance: Vec<f64>,
    /// Directional-hemispherical transmittance.
    pub transmittance: Vec<f64>,
}

impl MeasuredSpectrum {
    /// Parse `wavelength_nm,reflectance,transmittance` rows; lines starting with `#`
    /// and a header row are skipped, and the first `#` line is the provenance.
    pub fn parse(name: &'static str, text: &str) -> Result<MeasuredSpectrum> {
        let mut provenance = None;
        let (mut w, mut r, mut t) = (vec![], vec![], vec![]);
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if let Some(c) = line.strip_prefix('#') {
                provenance.get_or_insert_with(|| c.trim().to_string());
                continue;
            }
            if line.is_empty() || line.starts_with("wavelength") {
                continue;
            }
            let v: Vec<f64> = line
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<std::result::Result<_, _>>()
                .map_err(|_| Error::parse(format!("{name}: line {}: not numbers", n + 1)))?;
            if v.len() != 3 {
                return Err(Error::parse(format!(
                    "{name}: line {}: {} columns (allowed: 3)",
                    n + 1,
                    v.len()
                )));
            }
            if w.last().is_some_and(|&l| v[0] <= l) {
                return Err(Error::parse(format!(
                    "{name}: line {}: wavelengths must increase",
                    n + 1
                )));
            }
            w.push(v[0]);
            r.push(v[1]);
            t.push(v[2]);
        }
        if w.is_empty() {
            return Err(Error::parse(format!("{name}: no data")));
        }
        Ok(MeasuredSpectrum {
            name,
            provenance: provenance.unwrap_or_default(),
            wavelength_nm: w,
            reflectance: r,
            transmittance: t,
        })
    }

    /// Reflectance and transmittance at `wavelength_nm`, linearly interpolated
    /// between the measured points.
    pub fn at(&self, wavelength_nm: f64) -> Result<(f64, f64)> {
        let w = &self.wavelength_nm;
        let (lo, hi) = (w[0], w[w.len() - 1]);
        if !(wavelength_nm >= lo && wavelength_nm <= hi) {
            return Err(Error::invalid(
                "wavelength_nm",
                wavelength_nm,
                &format!("{lo} to {hi} nm (the range of the {} data)", self.name),
            ));
        }
        let k = w.partition_point(|&x| x < wavelength_nm);
        if w[k] == wavelength_nm {
            return Ok((self.reflectance[k], self.transmittance[k]));
        }
        let f = (wavelength_nm - w[k - 1]) / (w[k] - w[k - 1]);
        let lerp = |v: &[f64]| v[k - 1] * (1.0 - f) + v[k] * f;
        Ok((lerp(&self.reflectance), lerp(&self.transmittance)))
    }
}

/// The LOPEX93 soybean leaf (sample 0116), adaxial side at 8 degrees, 400-2500 nm at
/// 1 nm: the measured curve of the paper's Fig. 5 for phyllo. It is not the exact leaf
/// of the paper (whose Table 1 chlorophyll content is LOPEX's), so the comparison is
/// qualitative, as in the paper.
pub fn lopex_soybean() -> &'static MeasuredSpectrum {
    static S: OnceLock<MeasuredSpectrum> = OnceLock::new();
    S.get_or_init(|| {
        MeasuredSpectrum::parse(
            "LOPEX93 soybean 0116",
            include_str!("../data/lopex/lopex93_soybean_RT.csv"),
        )
        .expect("the shipped LOPEX file parses")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_soybean_spectrum_loads_with_its_provenance() {
        let s = lopex_soybean();
        assert_eq!(s.wavelength_nm.len(), 2101);
        assert_eq!(s.wavelength_nm[0], 400.0);
        assert_eq!(*s.wavelength_nm.last().unwrap(), 2500.0);
        assert!(
            s.provenance.contains("LOPEX sample 0116"),
            "{}",
            s.provenance
        );
        assert_eq!(s.at(550.0).unwrap(), (0.128, 0.159));
        let (r, _) = s.at(400.5).unwrap();
        assert!((r - 0.0371).abs() < 1e-12);
        assert!(s.at(399.0).is_err() && s.at(f64::NAN).is_err());
    }

    #[test]
    fn malformed_rows_are_refused() {
        assert!(MeasuredSpectrum::parse("x", "400,0.1\n").is_err());
        assert!(MeasuredSpectrum::parse("x", "400,0.1,a\n").is_err());
        assert!(MeasuredSpectrum::parse("x", "401,0.1,0.1\n400,0.1,0.1\n").is_err());
        assert!(MeasuredSpectrum::parse("x", "# only a comment\n").is_err());
    }
}
