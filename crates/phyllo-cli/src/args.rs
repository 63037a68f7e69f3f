//! The arguments several commands share, flattened into each (`#[command(flatten)]`),
//! and their parsers: each value is checked by the core's own rule, so a bad value
//! gets the core's one-line message naming the field and what is allowed.

use crate::Failure;
use clap::{Args, ValueEnum};
use phyllo_core::{presets, Leaf, Side, Source};
use std::path::PathBuf;

/// Where the leaf comes from.
#[derive(Args, Debug, Clone)]
pub struct LeafArgs {
    #[command(flatten)]
    src: LeafSource,
    /// The model of a reference JSON sample file given with --leaf: abmb (bifacial) or
    /// abmu (unifacial; the file's palisade ratio is ignored).
    #[arg(long, value_enum, value_name = "MODEL")]
    model: Option<ModelArg>,
}

/// Exactly one of --preset and --leaf.
#[derive(Args, Debug, Clone)]
#[group(id = "leafsrc", required = true, multiple = false)]
pub struct LeafSource {
    /// A preset leaf (see `phyllo presets`), e.g. soybean-1997.
    #[arg(long, value_name = "NAME", group = "leafsrc")]
    preset: Option<String>,
    /// A leaf file: TOML with a `model` key and the model's parameters, or a sample
    /// file of the ABM-B/ABM-U reference program (JSON, its own keys) with --model.
    #[arg(long, value_name = "FILE", group = "leafsrc")]
    leaf: Option<PathBuf>,
}

/// The models a reference JSON sample file can be run with.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum ModelArg {
    /// ABM-B, bifacial.
    Abmb,
    /// ABM-U, unifacial.
    Abmu,
}

impl LeafArgs {
    /// The leaf named by `--preset` or `--leaf`.
    pub fn load(&self) -> Result<Leaf, Failure> {
        let model = self.model.map(|m| match m {
            ModelArg::Abmb => "abmb",
            ModelArg::Abmu => "abmu",
        });
        if let Some(name) = &self.src.preset {
            if model.is_some() {
                return Err(Failure::Input(
                    "invalid --model: it applies only to a reference JSON sample file given \
                     with --leaf (a preset has its model)"
                        .into(),
                ));
            }
            return Ok(presets::preset(name)?);
        }
        let path = self
            .src
            .leaf
            .as_ref()
            .expect("clap requires one of the two");
        let bytes = std::fs::read(path).map_err(|e| {
            Failure::Input(format!(
                "cannot read leaf file {}: {}",
                path.display(),
                crate::output::io_reason(&e)
            ))
        })?;
        // The core names the model `model`; here the user gave it as --model.
        Leaf::read(&bytes, &path.display().to_string(), model).map_err(|e| match e {
            phyllo_core::Error::InvalidParameter {
                field,
                value,
                allowed,
            } if field == "model" => {
                Failure::Input(format!("invalid --model: {value} (allowed: {allowed})"))
            }
            e => e.into(),
        })
    }
}

/// The seed and the threads of a run.
#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// Seed of the random streams, an integer from 0 to 2^64 - 1: the same seed gives
    /// the same numbers on any number of threads.
    #[arg(long, value_name = "S", default_value = "0", value_parser = parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// Worker threads, an integer from 1 to 1024; default all cores. Never changes a
    /// result.
    #[arg(long, value_name = "N", value_parser = parse_threads, allow_hyphen_values = true)]
    pub threads: Option<usize>,
}

/// Where and how a command writes its result.
#[derive(Args, Debug, Clone)]
pub struct OutputArgs {
    /// Output format.
    #[arg(long, value_enum, default_value = "csv")]
    pub format: Format,
    /// Write the output to FILE instead of standard output (atomically: a regular file
    /// is replaced whole or not at all; a device or pipe is written in place); `-`:
    /// standard output. Without --out the table is printed unless --plot is given.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Also draw the result to FILE.png; needs the phyllo Python package with
    /// matplotlib.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
}

/// Machine-readable output formats.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    Csv,
    Json,
}

/// The sides a run measures.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum SideArg {
    Adaxial,
    Abaxial,
    Both,
}

impl SideArg {
    /// The core's sides.
    pub fn sides(self) -> Vec<Side> {
        match self {
            SideArg::Adaxial => vec![Side::Adaxial],
            SideArg::Abaxial => vec![Side::Abaxial],
            SideArg::Both => vec![Side::Adaxial, Side::Abaxial],
        }
    }
}

/// The light source.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum SourceArg {
    /// The paper's 8-mm disk emitter at 30 mm and 40-mm^2 specimen (rays spread ~15 deg).
    Disk,
    /// A collimated beam along the nominal direction.
    Collimated,
}

impl SourceArg {
    /// The core's source.
    pub fn source(self) -> Source {
        match self {
            SourceArg::Disk => Source::Disk,
            SourceArg::Collimated => Source::Collimated,
        }
    }
}

/// Parsed wavelengths.
#[derive(Debug, Clone)]
pub struct Wavelengths(pub Vec<f64>);

fn core<T>(r: phyllo_core::Result<T>) -> Result<T, String> {
    r.map_err(|e| e.to_string())
}

/// A number for `field`, or the core's message.
fn number(field: &str, s: &str) -> Result<f64, String> {
    s.trim().parse::<f64>().map_err(|_| {
        phyllo_core::Error::invalid(field, phyllo_core::error::quoted(s), "a number").to_string()
    })
}

/// An integer for `field` in `0..=u64::MAX`, or a message saying what is allowed.
fn integer(field: &str, s: &str, allowed: &str) -> Result<u64, String> {
    s.trim().parse::<u64>().map_err(|_| {
        phyllo_core::Error::invalid(field, phyllo_core::error::quoted(s), allowed).to_string()
    })
}

/// `START:END:STEP` (END included) or a list `450,550,680`, nm.
pub fn parse_wavelengths(s: &str) -> Result<Wavelengths, String> {
    core(phyllo_core::options::parse_wavelengths(s)).map(Wavelengths)
}

/// An angle of incidence in `[0, 90)` degrees.
pub fn parse_incidence(s: &str) -> Result<f64, String> {
    let v = number("incidence_deg", s)?;
    core(phyllo_core::error::check_range(
        "incidence_deg",
        v,
        0.0,
        true,
        90.0,
        false,
    ))
}

/// A tolerance (95% half-width) from 1e-6 to 0.5.
pub fn parse_tolerance(s: &str) -> Result<f64, String> {
    let v = number("tolerance", s)?;
    core(phyllo_core::measurement::rays_for_tolerance(v)).map(|_| v)
}

/// A ray count from 1 to 10^12.
pub fn parse_rays(s: &str) -> Result<u64, String> {
    let n = integer(
        "rays",
        s,
        "an integer from 1 to 10^12 (per side and wavelength)",
    )?;
    core(phyllo_core::measurement::check_rays("rays", n))
}

/// A thread count from 1 to 1024.
pub fn parse_threads(s: &str) -> Result<usize, String> {
    let n = integer(
        "threads",
        s,
        "an integer from 1 to 1024 (default: all cores)",
    )?;
    core(phyllo_core::options::check_threads(n))
}

/// A seed from 0 to 2^64 - 1.
pub fn parse_seed(s: &str) -> Result<u64, String> {
    integer(
        "seed",
        s,
        "an integer from 0 to 2^64 - 1 (18446744073709551615)",
    )
}

/// An exact-solver grid: a multiple of 4 from 8 to 256.
pub fn parse_grid(s: &str) -> Result<usize, String> {
    let allowed = "a multiple of 4 from 8 to 256";
    let n = integer("grid", s, allowed)?;
    let n = usize::try_from(n)
        .map_err(|_| phyllo_core::Error::invalid("grid", n, allowed).to_string())?;
    core(phyllo_core::exact::check_grid(n))
}

/// A core error with its field named as the option that carries it (`rays` is
/// `--rays`, `roulette` is `--no-roulette`, ...).
pub fn as_options(e: phyllo_core::Error) -> Failure {
    use phyllo_core::Error;
    match e {
        Error::InvalidParameter {
            field,
            value,
            allowed,
        } => {
            let flag = match field.as_str() {
                "incidence_deg" => "--incidence",
                "wavelengths" | "wavelengths_nm" => "--wavelengths",
                "roulette" => "--no-roulette",
                "rays" => "--rays",
                "tolerance" => "--tolerance",
                "grid" => "--grid",
                "estimator" => "--estimator",
                "seed" => "--seed",
                "threads" => "--threads",
                "side" => "--side",
                "source" => "--source",
                "patches" => "--patches",
                "azimuth_deg" => "--azimuth",
                "max_events" => "--max-events",
                _ => "",
            };
            let field = if flag.is_empty() {
                field
            } else {
                flag.to_string()
            };
            Failure::Input(format!("invalid {field}: {value} (allowed: {allowed})"))
        }
        e => e.into(),
    }
}
