//! `phyllo`: the command-line front end of phyllo-core. Thin: it parses arguments,
//! calls the same core functions the Python package calls, and writes CSV, JSON and
//! (through the Python package) PNG files.

mod bench;
mod bench_abm;
mod bench_bsdf;
mod bench_exact;
mod figures;
mod gonio;
mod interactions;
mod output;
mod validate;

use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use phyllo_core::measurement::rays_for_tolerance;
use phyllo_core::{
    presets, Control, Error, Estimator, Leaf, Request, Side, Source, Spectrophotometer,
};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Spectral reflectance and transmittance of plant leaves from the algorithmic BDF
/// model (Baranoski & Rokne 1997), measured by virtual instruments.
#[derive(Parser, Debug)]
#[command(name = "phyllo", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Spectral reflectance and transmittance with a virtual spectrophotometer and
    /// integrating sphere (spec 3.1).
    Spectrum(SpectrumArgs),
    /// List every preset leaf with its source.
    Presets,
    /// Run the engine's benchmarks and print (or write) a Markdown report.
    Bench(bench::BenchArgs),
    /// BRDF and BTDF per patch of a collector sphere with a virtual goniophotometer
    /// (spec 3.2; the paper's Figure 7).
    Gonio(gonio::GonioArgs),
    /// Histogram of interface visits per ray, with the shares of rays reflected,
    /// transmitted and absorbed (spec 3.3; the paper's Figure 8).
    Interactions(interactions::InteractionsArgs),
    /// Regenerate the paper's Figures 5-8 for the soybean leaf as PNGs and a Markdown
    /// report (index.md) that checks each claim with measured numbers.
    Figures(figures::FiguresArgs),
    /// The ABM-U corn leaf (corn-0141) against its measured LOPEX93 spectra, 400-2500
    /// nm: RMS differences per region in DIR/abm-validation.md, and a PNG.
    Validate(validate::ValidateArgs),
    /// Render a scene of soybean-like leaves lit from the front and from behind with
    /// the leaf as a Mitsuba 3 BSDF (runs `python -m phyllo.render ARGS`; see
    /// `phyllo render --help`).
    #[command(disable_help_flag = true)]
    Render(Forwarded),
    /// Export a leaf for renderers without a plugin: pbrt-v4 spectra, a spectral table,
    /// sRGB colours under D65 and the tabulated BSDF (runs `python -m phyllo.export
    /// ARGS`; see `phyllo export --help`).
    #[command(disable_help_flag = true)]
    Export(Forwarded),
}

/// Arguments handed unchanged to a module of the Python package.
#[derive(Args, Debug)]
pub struct Forwarded {
    /// The module's arguments (`--help` for its own help).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, num_args = 0..)]
    args: Vec<String>,
}

#[derive(Args, Debug, Clone)]
pub struct LeafArgs {
    #[command(flatten)]
    src: LeafSource,
    /// The model of a reference JSON sample file given with --leaf: abmb (bifacial) or
    /// abmu (unifacial; the file's palisade ratio is ignored).
    #[arg(long, value_enum, value_name = "MODEL")]
    model: Option<ModelArg>,
}

/// Where the leaf comes from: exactly one of --preset and --leaf.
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

impl ModelArg {
    fn name(self) -> &'static str {
        match self {
            ModelArg::Abmb => "abmb",
            ModelArg::Abmu => "abmu",
        }
    }
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
enum SideArg {
    Adaxial,
    Abaxial,
    Both,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
enum SourceArg {
    /// The paper's 8-mm disk emitter at 30 mm and 40-mm^2 specimen (rays spread ~15 deg).
    Disk,
    /// A collimated beam along the nominal direction.
    Collimated,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
enum EstimatorArg {
    /// One walk per ray and wavelength (spec 4.1).
    Analog,
    /// Spectral path reuse (spec 4.2).
    White,
    /// No rays: the walk's expected values solved on a grid of direction cosines.
    Exact,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    Csv,
    Json,
}

#[derive(Args, Debug)]
struct SpectrumArgs {
    #[command(flatten)]
    leaf: LeafArgs,
    /// Side facing the light: adaxial (face), abaxial (back) or both.
    #[arg(long, value_enum, default_value = "adaxial")]
    side: SideArg,
    /// Wavelengths in nm: START:END:STEP (END included) or a list 450,550,680.
    /// Default: the model's grid (400:700:5 for abm97).
    #[arg(long, value_name = "NM", value_parser = parse_wavelengths, allow_hyphen_values = true)]
    wavelengths: Option<Wavelengths>,
    /// Nominal angle of incidence from the normal, degrees, in [0, 90).
    #[arg(long, value_name = "DEG", default_value = "8", value_parser = parse_incidence, allow_hyphen_values = true)]
    incidence: f64,
    /// Light source.
    #[arg(long, value_enum, default_value = "disk")]
    source: SourceArg,
    /// Rays per side and wavelength (integer >= 1). Overrides --tolerance.
    #[arg(long, value_name = "N", value_parser = parse_rays, allow_hyphen_values = true, conflicts_with = "tolerance")]
    rays: Option<u64>,
    /// Wanted 95% half-width of every value (adaptive precision): rays are shot in
    /// batches until 1.96 standard errors of every reflectance, transmittance and
    /// absorptance are below T, at most ceil(1.96^2 / (4 T^2)) rays per value (spec
    /// 3.1; 960,400 for the default 0.001, the paper's 10^6).
    #[arg(long, value_name = "T", default_value = "0.001", value_parser = parse_tolerance, allow_hyphen_values = true)]
    tolerance: f64,
    /// Estimator: analog (one walk per ray and wavelength, the paper's; the definition),
    /// white (spectral path reuse: one walk per ray for every wavelength; only for
    /// models whose refractive indices do not vary with wavelength) or exact (no rays:
    /// the walk's expected reflectance and transmittance solved as a linear transport
    /// problem on a grid of direction cosines, see --grid; --rays and --tolerance do
    /// not apply). Default: white where it applies (abm97), else analog.
    #[arg(long, value_enum)]
    estimator: Option<EstimatorArg>,
    /// Cells of the exact solver's grid in mu = |cos theta| (a multiple of 4 from 8 to
    /// 256; default 32 for abmb and abmu, 24 for abm97 and abm97-reduced). Each
    /// value is solved on three nested grids of N, N/2 and N/4 cells and extrapolated;
    /// the *_se columns then hold the discretisation error estimate, the larger change
    /// of R and T between N and N/2 (conservative: typically fifty to a hundred times
    /// the actual error). Only with --estimator exact.
    #[arg(long, value_name = "N", value_parser = parse_grid, allow_hyphen_values = true)]
    grid: Option<usize>,
    /// Turn off Russian roulette in the white estimator (it changes no result beyond
    /// noise; off, walks run until they leave the leaf).
    #[arg(long)]
    no_roulette: bool,
    /// Seed of the random streams: the same seed gives the same numbers on any number
    /// of threads.
    #[arg(long, value_name = "S", default_value = "0")]
    seed: u64,
    /// Worker threads (integer >= 1); default all cores.
    #[arg(long, value_name = "N", value_parser = parse_threads, allow_hyphen_values = true)]
    threads: Option<usize>,
    /// Output format.
    #[arg(long, value_enum, default_value = "csv")]
    format: Format,
    /// Write the output to FILE instead of standard output.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Also draw the spectrum (reflectance and transmittance panels) to FILE.png;
    /// needs the phyllo Python package with matplotlib.
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
}

/// A parsed wavelength list.
#[derive(Debug, Clone)]
pub struct Wavelengths(pub Vec<f64>);

fn parse_f64(field: &str, s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .map_err(|_| format!("invalid {field}: {s:?} (allowed: a number)"))
}

/// Parse `START:END:STEP` (inclusive) or a comma-separated list.
pub fn parse_wavelengths(s: &str) -> Result<Wavelengths, String> {
    let bad = |why: &str| format!("invalid wavelengths: {s:?} ({why})");
    if s.contains(':') {
        let parts: Vec<&str> = s.split(':').collect();
        if parts.len() != 3 {
            return Err(bad("allowed: START:END:STEP in nm, END included"));
        }
        let start = parse_f64("wavelengths START", parts[0])?;
        let end = parse_f64("wavelengths END", parts[1])?;
        let step = parse_f64("wavelengths STEP", parts[2])?;
        if !(start.is_finite() && end.is_finite() && step.is_finite()) {
            return Err(bad("allowed: finite numbers"));
        }
        if step <= 0.0 {
            return Err(bad("allowed: STEP > 0"));
        }
        if end < start {
            return Err(bad("allowed: END >= START"));
        }
        let n = ((end - start) / step + 1e-9).floor() as usize + 1;
        if n > 1_000_000 {
            return Err(bad("allowed: at most 1,000,000 wavelengths"));
        }
        Ok(Wavelengths(
            (0..n).map(|i| start + step * i as f64).collect(),
        ))
    } else {
        let v = s
            .split(',')
            .map(|p| parse_f64("wavelengths", p))
            .collect::<Result<Vec<f64>, String>>()?;
        if v.is_empty() {
            return Err(bad("allowed: at least one wavelength"));
        }
        Ok(Wavelengths(v))
    }
}

fn parse_incidence(s: &str) -> Result<f64, String> {
    let v = parse_f64("incidence", s)?;
    phyllo_core::error::check_range("incidence_deg", v, 0.0, true, 90.0, false)
        .map_err(|e| e.to_string())
}

fn parse_tolerance(s: &str) -> Result<f64, String> {
    let v = parse_f64("tolerance", s)?;
    rays_for_tolerance(v).map(|_| v).map_err(|e| e.to_string())
}

fn parse_count(field: &str, s: &str) -> Result<u64, String> {
    match s.trim().parse::<u64>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("invalid {field}: {s} (allowed: an integer >= 1)")),
    }
}

fn parse_rays(s: &str) -> Result<u64, String> {
    parse_count("rays", s)
}

fn parse_threads(s: &str) -> Result<usize, String> {
    parse_count("threads", s).map(|n| n as usize)
}

fn parse_grid(s: &str) -> Result<usize, String> {
    let n = parse_count("grid", s)? as usize;
    phyllo_core::exact::check_grid(n).map_err(|e| e.to_string())
}

/// A failure the CLI reports: bad input (exit 2) or a failure at run time (exit 1).
#[derive(Debug)]
pub enum Failure {
    /// Bad input: one line, exit code 2.
    Input(String),
    /// Something else went wrong: exit code 1.
    Runtime(String),
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        match e {
            Error::Cancelled => Failure::Runtime("cancelled".into()),
            e => Failure::Input(e.to_string()),
        }
    }
}

/// Load the leaf named by `--preset` or `--leaf`.
pub fn load_leaf(args: &LeafArgs) -> Result<Leaf, Failure> {
    if let Some(name) = &args.src.preset {
        if args.model.is_some() {
            return Err(Failure::Input(
                "invalid --model: it applies only to a reference JSON sample file given with \
                 --leaf (a preset has its model)"
                    .into(),
            ));
        }
        return Ok(presets::preset(name)?);
    }
    let path = args
        .src
        .leaf
        .as_ref()
        .expect("clap requires one of the two");
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::Input(format!("cannot read leaf file {}: {e}", path.display())))?;
    let source = path.display().to_string();
    // A reference sample file is JSON: a `.json` name, or text that opens with `{`
    // (which a TOML file cannot).
    let is_json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
        || text.trim_start().starts_with('{');
    match (is_json, args.model) {
        (true, Some(m)) => Ok(Leaf::from_sample_json(&text, m.name(), &source)?),
        (true, None) => Err(Failure::Input(format!(
            "missing --model for {source}: a reference JSON sample file does not say its \
             model (allowed: --model abmb or --model abmu)"
        ))),
        (false, Some(_)) => Err(Failure::Input(format!(
            "invalid --model: it applies only to a reference JSON sample file; {source} is a \
             TOML leaf file, whose `model` key names its model"
        ))),
        (false, None) => Ok(Leaf::from_toml(&text, &source)?),
    }
}

/// A progress bar on stderr that appears once a run has lasted a second, and only
/// when stderr is a terminal.
pub struct Progress {
    bar: ProgressBar,
    start: Instant,
    shown: AtomicBool,
}

impl Progress {
    /// A bar for `total` rays.
    pub fn new(total: u64) -> Self {
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden());
        bar.set_style(
            ProgressStyle::with_template(
                "{bar:40} {percent:>3}% {human_pos}/{human_len} rays, eta {eta}",
            )
            .expect("valid template"),
        );
        Progress {
            bar,
            start: Instant::now(),
            shown: AtomicBool::new(false),
        }
    }

    /// Count finished rays.
    pub fn inc(&self, n: u64) {
        if !self.shown.load(Ordering::Relaxed)
            && self.start.elapsed().as_secs_f64() > 1.0
            && !self.shown.swap(true, Ordering::Relaxed)
        {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
        }
        self.bar.inc(n);
    }

    /// Remove the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

fn spectrum(a: SpectrumArgs) -> Result<(), Failure> {
    let leaf = load_leaf(&a.leaf)?;
    let wavelengths = match a.wavelengths {
        Some(w) => w.0,
        None => leaf.default_wavelengths_nm(),
    };
    for &w in &wavelengths {
        leaf.stack(w)?; // every wavelength checked before any work
    }
    let sides = match a.side {
        SideArg::Adaxial => vec![Side::Adaxial],
        SideArg::Abaxial => vec![Side::Abaxial],
        SideArg::Both => vec![Side::Adaxial, Side::Abaxial],
    };
    let source = match a.source {
        SourceArg::Disk => Source::Disk,
        SourceArg::Collimated => Source::Collimated,
    };
    let estimator = match a.estimator {
        Some(EstimatorArg::Analog) => Estimator::Analog,
        Some(EstimatorArg::White) => Estimator::White,
        Some(EstimatorArg::Exact) => Estimator::Exact,
        None if leaf.indices_constant() => Estimator::White,
        None => Estimator::Analog,
    };
    let exact = estimator == Estimator::Exact;
    if a.grid.is_some() && !exact {
        return Err(Failure::Input(
            "invalid --grid: it applies only to --estimator exact".into(),
        ));
    }
    if a.rays.is_some() && exact {
        return Err(Failure::Input(
            "invalid --rays: --estimator exact shoots no rays (its precision is set by --grid)"
                .into(),
        ));
    }
    let instrument = Spectrophotometer::new(source, a.incidence)?;
    let mut request = Request::new(sides, wavelengths, 1, a.seed).with_estimator(estimator);
    request.roulette = !a.no_roulette;
    request.grid = a.grid;
    let request = match a.rays {
        Some(n) => Request { rays: n, ..request },
        None if exact => request,
        None => request.with_tolerance(a.tolerance)?,
    };
    if estimator == Estimator::White {
        // Refuse early (exit 2) where path reuse does not apply.
        phyllo_core::estimator::white_geometry(&leaf, &request.wavelengths_nm)?;
    }
    let (rays, tolerance) = if exact {
        (0, None)
    } else {
        (request.rays, request.tolerance)
    };
    output::check_writable(a.out.as_deref())?;
    output::check_writable(a.plot.as_deref())?;
    let total = rays * (request.sides.len() * request.wavelengths_nm.len()) as u64;
    let started = Instant::now();
    let progress = Progress::new(total);
    let report = |n: u64| progress.inc(n);
    let control = Control {
        threads: a.threads,
        progress: Some(&report),
        cancel: None,
    };
    let spectrum = instrument.measure(&leaf, &request, &control)?;
    progress.finish();
    if tolerance.is_some() && std::io::stderr().is_terminal() {
        let used = spectrum.sides.iter().flat_map(|s| s.rays.iter().copied());
        let (lo, hi) = used.fold((u64::MAX, 0), |(lo, hi), n| (lo.min(n), hi.max(n)));
        eprintln!(
            "phyllo: {lo} to {hi} rays per value ({} walks, {:.2} s, estimator {})",
            spectrum.total_rays(),
            started.elapsed().as_secs_f64(),
            estimator.name()
        );
    }
    let mut meta = output::Meta {
        leaf: leaf.to_json(),
        instrument: serde_json::json!({
            "name": "spectrophotometer",
            "source": source.name(),
            "incidence_deg": a.incidence,
            "rays": rays,
            "tolerance": tolerance,
            "seed": a.seed,
            "estimator": estimator.name(),
            "roulette": estimator == Estimator::White && request.roulette,
        }),
    };
    if exact {
        meta.instrument["grid"] =
            serde_json::json!(request.grid.unwrap_or_else(|| leaf.exact_settings().grid));
    }
    let json = output::spectrum_json(&meta, &spectrum);
    if let Some(png) = &a.plot {
        output::plot("spectrum", &json, png)?;
        eprintln!("wrote {}", png.display());
    }
    let text = match a.format {
        Format::Csv => output::spectrum_csv(&spectrum),
        Format::Json => serde_json::to_string_pretty(&json).expect("json") + "\n",
    };
    output::emit(&text, a.out.as_deref())
}

fn list_presets() -> Result<(), Failure> {
    println!("name,model,source");
    for p in presets::PRESETS {
        println!("{},{},\"{}\"", p.name, p.model, p.source);
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                    ExitCode::from(2)
                } else {
                    ExitCode::SUCCESS
                };
            }
            // One line: clap's message without its usage block.
            let rendered = e.render().to_string();
            let line = rendered
                .lines()
                .take_while(|l| !l.trim().is_empty() && !l.starts_with("Usage:"))
                .map(str::trim)
                .collect::<Vec<_>>()
                .join(" ");
            eprintln!("phyllo: {}", line.trim_start_matches("error: "));
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Spectrum(a) => spectrum(a),
        Command::Presets => list_presets(),
        Command::Bench(a) => bench::run(a),
        Command::Gonio(a) => gonio::run(a),
        Command::Interactions(a) => interactions::run(a),
        Command::Figures(a) => figures::run(a),
        Command::Validate(a) => validate::run(a),
        Command::Render(a) => return output::forward("phyllo.render", &a.args),
        Command::Export(a) => return output::forward("phyllo.export", &a.args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(m)) => {
            eprintln!("phyllo: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Runtime(m)) => {
            eprintln!("phyllo: {m}");
            ExitCode::from(1)
        }
    }
}
