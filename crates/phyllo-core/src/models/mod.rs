//! Models are stack builders: functions from leaf parameters and a wavelength to a
//! [`Stack`]. The walk never knows which model built the stack it runs.

pub mod abm2006;
pub mod abm97;
pub mod dorsiventral;
pub mod parameters;

use crate::error::{Error, Result};
use crate::stack::Stack;
use abm2006::{Abm2006, Kind};
use abm97::Abm97;
use dorsiventral::Dorsiventral;
use serde::de::DeserializeOwned;
use serde::Serialize;

/// The model names phyllo knows.
/// `dorsiventral` is phyllo's own extension of `abmb`; the others are the authors' models.
pub const MODELS: &[&str] = &["abm97", "abm97-reduced", "abmb", "abmu", "dorsiventral"];

/// A leaf: a model and its parameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "model")]
pub enum Leaf {
    /// Baranoski & Rokne 1997, four interfaces (spec 2.1).
    #[serde(rename = "abm97")]
    Abm97(Abm97),
    /// The same reduced to interfaces 1 and 2 (spec 2.1, paper section 5).
    #[serde(rename = "abm97-reduced")]
    Abm97Reduced(Abm97),
    /// ABM-B, the bifacial model for 400-2500 nm (spec 2.2).
    #[serde(rename = "abmb")]
    Abmb(Abm2006),
    /// ABM-U, the unifacial model for 400-2500 nm (spec 2.2).
    #[serde(rename = "abmu")]
    Abmu(Abm2006),
    /// phyllo's two-face extension of ABM-B: absorbers shared between the palisade
    /// and the spongy tissue, each face with its own surface (not one of the
    /// authors' models; `models::dorsiventral`).
    #[serde(rename = "dorsiventral")]
    Dorsiventral(Dorsiventral),
}

/// A reader's (serde's) message about `source` in the project's words: the key, the
/// value it holds (when known) and what is allowed, without the reader's own
/// vocabulary (`as i128`, `unit variant`, `struct X with 13 elements`, a `?` path).
pub(crate) fn reader_error(source: &str, path: &str, given: Option<String>, msg: &str) -> Error {
    let msg = crate::error::one_line(msg.trim());
    let words = |m: &str| {
        m.replace(" as i128", "")
            .replace(" as u128", "")
            .replace(" as i64", "")
            .replace("string only", "a string")
            .replace("f64", "a number")
            .replace("a boolean", "true or false")
            .replace("any valid TOML value", "a number that fits in 64 bits")
    };
    let path = if path == "?" || path == "." { "" } else { path };
    if msg.contains("struct ReferenceSample") {
        return Error::parse(format!(
            "{source}: not a sample file of the reference program (allowed: a JSON object \
             with its keys wholeLeafThickness, mesophyllFraction, ...)"
        ));
    }
    if let (Some(rest), false) = (msg.strip_prefix("unknown field "), path.is_empty()) {
        let allowed = rest.split_once("expected ").map_or("", |(_, e)| e);
        return Error::parse(format!(
            "{source}: unknown key {path} (allowed: {})",
            words(allowed)
        ));
    }
    if let (false, Some(value), Some((_, expected))) =
        (path.is_empty(), given, msg.split_once("expected "))
    {
        return Error::invalid(path, value, &words(expected));
    }
    let msg = words(&msg)
        .replace("unknown field", "unknown key")
        .replace("missing field", "missing key");
    if path.is_empty() {
        Error::parse(format!("{source}: {msg}"))
    } else {
        Error::parse(format!("{source}: {path}: {msg}"))
    }
}

/// The first line of a TOML parse error, with its line number.
fn toml_error(source: &str, text: &str, e: &toml::de::Error) -> Error {
    let msg = e
        .message()
        .trim()
        .replace('\n', " ")
        .replace(" as i128", "")
        .replace(
            "expected any valid TOML value",
            "allowed: a number that fits in 64 bits",
        );
    match e.span() {
        Some(span) => {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            Error::parse(format!("{source}: line {line}: {msg}"))
        }
        None => Error::parse(format!("{source}: {msg}")),
    }
}

/// The numeric parameters of `model` with their units and tested ranges
/// ([`parameters::Parameter`]); `None` for an unknown model.
pub fn parameters(model: &str) -> Option<&'static [parameters::Parameter]> {
    match model {
        "abm97" => Some(&abm97::PARAMETERS[..]),
        "abm97-reduced" => Some(&abm97::PARAMETERS[..6]),
        "abmb" => Some(&abm2006::PARAMETERS[..]),
        "abmu" => Some(&abm2006::UNIFACIAL_PARAMETERS[..]),
        "dorsiventral" => Some(&dorsiventral::PARAMETERS[..]),
        _ => None,
    }
}

impl Leaf {
    /// The model's name as written in leaf files.
    pub fn model(&self) -> &'static str {
        match self {
            Leaf::Abm97(_) => "abm97",
            Leaf::Abm97Reduced(_) => "abm97-reduced",
            Leaf::Abmb(_) => "abmb",
            Leaf::Abmu(_) => "abmu",
            Leaf::Dorsiventral(_) => "dorsiventral",
        }
    }

    /// Parse a TOML leaf description; `source` names it in error messages.
    /// The `model` key selects the model; unknown keys are an error.
    pub fn from_toml(text: &str, source: &str) -> Result<Leaf> {
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e| toml_error(source, text, &e))?;
        let model = match table.remove("model") {
            Some(toml::Value::String(s)) => s,
            Some(v) => {
                return Err(Error::invalid(
                    "model",
                    v,
                    &format!("a string, one of {}", MODELS.join(", ")),
                ))
            }
            None => {
                return Err(Error::parse(format!(
                    "{source}: missing key `model` (one of {})",
                    MODELS.join(", ")
                )))
            }
        };
        Leaf::from_table(&model, toml::Value::Table(table), source)
    }

    /// Build a leaf of model `model` from the remaining keys of a table.
    pub fn from_table(model: &str, value: toml::Value, source: &str) -> Result<Leaf> {
        fn parse<T: DeserializeOwned>(v: toml::Value, source: &str) -> Result<T> {
            let keys = v.clone();
            serde_path_to_error::deserialize::<_, T>(v).map_err(|e| {
                let path = e.path().to_string();
                let given = keys.get(&path).map(|x| x.to_string());
                reader_error(source, &path, given, e.inner().message())
            })
        }
        let leaf = match model {
            "abm97" => Leaf::Abm97(parse(value, source)?),
            "abm97-reduced" => Leaf::Abm97Reduced(parse(value, source)?),
            "abmb" => Leaf::Abmb(parse(value, source)?),
            "abmu" => Leaf::Abmu(parse(value, source)?),
            "dorsiventral" => Leaf::Dorsiventral(parse(value, source)?),
            other => {
                return Err(Error::UnknownModel {
                    name: crate::error::quoted(other),
                    allowed: MODELS.join(", "),
                })
            }
        };
        leaf.validate()?;
        Ok(leaf)
    }

    /// Read one of the ABM-B/ABM-U reference program's JSON sample files (its own key
    /// names: `wholeLeafThickness`, `mesophyllFraction`, `linginConcentration`, ...)
    /// as a leaf of `model` (`"abmb"` or `"abmu"`; the files do not say which). For
    /// `abmu` the file's palisade aspect ratio is ignored.
    pub fn from_sample_json(text: &str, model: &str, source: &str) -> Result<Leaf> {
        match model {
            "abmb" => Ok(Leaf::Abmb(Abm2006::from_sample_json(
                text,
                Kind::Bifacial,
                source,
            )?)),
            "abmu" => Ok(Leaf::Abmu(Abm2006::from_sample_json(
                text,
                Kind::Unifacial,
                source,
            )?)),
            other => Err(Error::invalid(
                "model",
                other,
                "abmb or abmu for a reference JSON sample file",
            )),
        }
    }

    /// Read a leaf file's contents: TOML with a `model` key, or a sample file of the
    /// ABM-B/ABM-U reference program (JSON with its own keys: a `.json` name, or text
    /// opening with `{`, which TOML cannot), whose model (`"abmb"` or `"abmu"`) must
    /// then be given as `model`; `source` names the file in messages.
    pub fn read(bytes: &[u8], source: &str, model: Option<&str>) -> Result<Leaf> {
        let text = std::str::from_utf8(bytes).map_err(|e| {
            Error::parse(format!(
                "cannot read leaf file {}: not UTF-8 text (invalid byte at offset {})",
                crate::error::echo(source),
                e.valid_up_to()
            ))
        })?;
        let is_json =
            source.to_ascii_lowercase().ends_with(".json") || text.trim_start().starts_with('{');
        match (is_json, model) {
            (true, Some(m)) => Leaf::from_sample_json(text, m, source),
            (true, None) => Err(Error::invalid(
                "model",
                "(none)",
                &format!(
                    "abmb or abmu for {source}, a reference JSON sample file, which does not say its model"
                ),
            )),
            (false, Some(m)) => Err(Error::invalid(
                "model",
                crate::error::quoted(m),
                &format!(
                    "none for {source}, a TOML leaf file, whose `model` key names its model"
                ),
            )),
            (false, None) => Leaf::from_toml(text, source),
        }
    }

    /// Check every parameter.
    pub fn validate(&self) -> Result<()> {
        match self {
            Leaf::Abm97(p) => p.validate(false),
            Leaf::Abm97Reduced(p) => p.validate(true),
            Leaf::Abmb(p) => p.validate(Kind::Bifacial),
            Leaf::Abmu(p) => p.validate(Kind::Unifacial),
            Leaf::Dorsiventral(p) => p.validate(),
        }
    }

    /// The stack at one wavelength.
    pub fn stack(&self, wavelength_nm: f64) -> Result<Stack> {
        match self {
            Leaf::Abm97(p) => p.stack(wavelength_nm, false),
            Leaf::Abm97Reduced(p) => p.stack(wavelength_nm, true),
            Leaf::Abmb(p) => p.stack(wavelength_nm, Kind::Bifacial),
            Leaf::Abmu(p) => p.stack(wavelength_nm, Kind::Unifacial),
            Leaf::Dorsiventral(p) => p.stack(wavelength_nm),
        }
    }

    /// The stack at one wavelength of a leaf whose parameters [`Self::validate`] has
    /// accepted (a leaf's stacks at many wavelengths check its parameters once).
    pub(crate) fn stack_validated(&self, wavelength_nm: f64) -> Result<Stack> {
        match self {
            Leaf::Abm97(p) => p.stack_validated(wavelength_nm, false),
            Leaf::Abm97Reduced(p) => p.stack_validated(wavelength_nm, true),
            Leaf::Abmb(p) => p.stack_validated(wavelength_nm, Kind::Bifacial),
            Leaf::Abmu(p) => p.stack_validated(wavelength_nm, Kind::Unifacial),
            Leaf::Dorsiventral(p) => p.stack_validated(wavelength_nm),
        }
    }

    /// The stacks at every wavelength of `wavelengths_nm`, in parallel, all built before
    /// any work so that a bad wavelength fails first; the first bad one is reported.
    pub fn stacks(&self, wavelengths_nm: &[f64]) -> Result<Vec<Stack>> {
        use rayon::prelude::*;
        self.validate()?;
        let stacks: Vec<Result<Stack>> = wavelengths_nm
            .par_iter()
            .map(|&w| self.stack_validated(w))
            .collect();
        stacks.into_iter().collect()
    }

    /// The range of wavelengths the model's data covers, nm.
    pub fn wavelength_range_nm(&self) -> (f64, f64) {
        match self {
            Leaf::Abm97(p) | Leaf::Abm97Reduced(p) => p.wavelength_range_nm(),
            Leaf::Abmb(p) | Leaf::Abmu(p) => p.wavelength_range_nm(),
            Leaf::Dorsiventral(p) => p.wavelength_range_nm(),
        }
    }

    /// The default wavelength grid: 400-700 nm every 5 nm for `abm97` (the paper's
    /// range); the data's range, 400-2500 nm every 5 nm, for `abmb` and `abmu`.
    pub fn default_wavelengths_nm(&self) -> Vec<f64> {
        match self {
            Leaf::Abm97(_) | Leaf::Abm97Reduced(_) => {
                (0..=60).map(|i| 400.0 + 5.0 * i as f64).collect()
            }
            Leaf::Abmb(p) | Leaf::Abmu(p) => p.default_wavelengths_nm(),
            Leaf::Dorsiventral(p) => p.default_wavelengths_nm(),
        }
    }

    /// `(start_nm, step_nm)` when every parameter of the stack is looked up
    /// piecewise-constant on that grid (`abmb`, `abmu`: the reference program's
    /// look-up, spec 2.2), so that the stack is the same over each bin
    /// `[start + i step, start + (i + 1) step)`; `None` for models that interpolate.
    pub fn piecewise_grid_nm(&self) -> Option<(f64, f64)> {
        match self {
            Leaf::Abm97(_) | Leaf::Abm97Reduced(_) => None,
            Leaf::Abmb(_) | Leaf::Abmu(_) | Leaf::Dorsiventral(_) => {
                let c = crate::data::chlorophyll_ab();
                Some((c.start_nm, c.step_nm))
            }
        }
    }

    /// True when the refractive indices do not depend on wavelength (false for `abmb`,
    /// `abmu` and `dorsiventral`, whose indices are tabulated per 5 nm).
    pub fn indices_constant(&self) -> bool {
        matches!(self, Leaf::Abm97(_) | Leaf::Abm97Reduced(_))
    }

    /// The parameters as a JSON value (with the `model` key).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("leaf serialises")
    }
}

/// How the exact solver (`crate::exact`) discretises a model's leaves: what it needs
/// to know of the model, and nothing else.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExactSettings {
    /// The default number of cells of the grid in `mu` (a multiple of 4, see
    /// `exact::check_grid`).
    pub grid: usize,
    /// Gauss-Legendre nodes in a random split depth `p ~ U(0,1)` (ABM-U's mesophyll);
    /// unused by stacks without a split.
    pub split_nodes: usize,
}

impl Leaf {
    /// The exact solver's settings for this model's leaves.
    ///
    /// - `abmb`, grid 32: every set of refractive indices (165 over 400-2500 nm) has
    ///   its own operators. The lobe of light entering the abaxial epidermis from the
    ///   antidermal wall (interface 5, `down_T`) needs a finer grid than the other
    ///   lobes: the soybean spectrum is within 5.7e-5 of a grid of 128 at 32, 4.8e-4
    ///   at 16.
    /// - `dorsiventral`, grid 32, as ABM-B, whose interfaces and lobes it has.
    /// - `abmu`, grid 32: the corn leaf converges more slowly (its two mesophylls
    ///   around an air gap scatter light back and forth): within 9e-5 of a grid of 128
    ///   at 32, 3e-4 at 16. 12 nodes in the split depth: the corn leaf's values move by
    ///   at most 2e-7 from 12 to 24 nodes, 1.6e-5 with 8 (strong absorption makes the
    ///   integrand steep in `p`).
    /// - `abm97`, `abm97-reduced`, grid 24: indices constant over wavelength, so one
    ///   set of operators serves every wavelength; the soybean spectrum is within 1e-5
    ///   of a grid of 256.
    pub fn exact_settings(&self) -> ExactSettings {
        const SPLIT_NODES: usize = 12;
        match self {
            Leaf::Abmb(_) | Leaf::Abmu(_) | Leaf::Dorsiventral(_) => ExactSettings {
                grid: 32,
                split_nodes: SPLIT_NODES,
            },
            Leaf::Abm97(_) | Leaf::Abm97Reduced(_) => ExactSettings {
                grid: 24,
                split_nodes: SPLIT_NODES,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SOY: &str = r#"
model = "abm97"
eta_c = 1.6
ob = 5.0
eta_m = 1.41
chlorophyll_ug_cm2 = 43.62
mesophyll_thickness_cm = 0.0072
eta_a = 1.42
"#;

    #[test]
    fn table_1_file_parses_to_the_preset() {
        let leaf = Leaf::from_toml(SOY, "soy.toml").unwrap();
        assert_eq!(leaf, Leaf::Abm97(Abm97::soybean_1997()));
    }

    #[test]
    fn unknown_key_is_an_error() {
        let e = Leaf::from_toml(&format!("{SOY}\ncolour = 3\n"), "x.toml").unwrap_err();
        assert!(e.to_string().contains("colour"), "{e}");
    }

    #[test]
    fn malformed_toml_is_one_line_with_its_line_number() {
        let e = Leaf::from_toml("model = \"abm97\"\neta_c = = 1\n", "x.toml").unwrap_err();
        let s = e.to_string();
        assert!(!s.contains('\n') && s.contains("line 2"), "{s}");
    }

    #[test]
    fn unknown_model_and_nan_are_errors() {
        let e = Leaf::from_toml("model = \"prospect\"\n", "x.toml").unwrap_err();
        assert!(matches!(e, Error::UnknownModel { .. }));
        let e = Leaf::from_toml(&SOY.replace("ob = 5.0", "ob = nan"), "x.toml").unwrap_err();
        assert!(e.to_string().contains("invalid ob: NaN"), "{e}");
        let e = Leaf::from_toml(&SOY.replace("eta_m = 1.41", "eta_m = 0.9"), "x").unwrap_err();
        assert!(e.to_string().contains("eta_m"), "{e}");
    }

    #[test]
    fn missing_eta_a_is_fine_only_for_the_reduced_model() {
        let txt = SOY.replace("eta_a = 1.42\n", "");
        assert!(Leaf::from_toml(&txt, "x").is_err());
        let txt = txt.replace("\"abm97\"", "\"abm97-reduced\"");
        assert!(Leaf::from_toml(&txt, "x").is_ok());
    }
}
