//! `phyllo`: the command-line front end of phyllo-core. Thin: it parses arguments,
//! hands them to the core's policy ([`phyllo_core::MeasureOptions`]), calls the same
//! core functions the Python package calls, and writes CSV, JSON and (through the
//! Python package) PNG files.

mod args;
mod bench;
mod bench_abm;
mod bench_bsdf;
mod bench_exact;
mod figures;
mod gonio;
mod interactions;
mod output;
mod session;
mod validate;

use args::{
    parse_grid, parse_incidence, parse_rays, parse_tolerance, parse_wavelengths, LeafArgs,
    OutputArgs, RunArgs, SideArg, SourceArg, Wavelengths,
};
use clap::{Args, Parser, Subcommand, ValueEnum};
use phyllo_core::{presets, Error, Estimator, MeasureOptions};
use std::io::IsTerminal;
use std::process::ExitCode;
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
    /// sRGB colours under D65, the tabulated BSDF and glTF materials (runs `python -m
    /// phyllo.export ARGS`; see `phyllo export --help`).
    #[command(disable_help_flag = true)]
    Export(Forwarded),
    /// Canopy reflectance of a leaf through 4SAIL (prosail.run_sail), with a sensor's
    /// band values (runs `python -m phyllo.canopy ARGS`; see `phyllo canopy --help`).
    #[command(disable_help_flag = true)]
    Canopy(Forwarded),
    /// The leaf explorer in the browser: a local web app over the exact solver (runs
    /// `python -m phyllo.serve ARGS`; see `phyllo serve --help`).
    #[command(disable_help_flag = true)]
    Serve(Forwarded),
    /// Fit a model's leaf parameters to a measured reflectance and/or transmittance
    /// spectrum with the exact solver, with uncertainties and PROSPECT-unit contents
    /// (runs `python -m phyllo.invert ARGS`; see `phyllo invert --help`).
    #[command(disable_help_flag = true)]
    Invert(Forwarded),
    /// Measured leaves of both faces against phyllo's models and PROSPECT-D: per-face
    /// fit RMS, each face predicted from a fit of the other, seconds per leaf (runs
    /// `python -m phyllo.compare ARGS`; see `phyllo compare --help`).
    #[command(disable_help_flag = true)]
    Compare(Forwarded),
    /// A look-up table of many leaves (Sobol, Latin hypercube, random or grid
    /// samples) into a resumable Zarr store, on Dask (runs `python -m phyllo.lut
    /// ARGS`; see `phyllo lut --help`).
    #[command(disable_help_flag = true)]
    Lut(Forwarded),
}

/// Arguments handed unchanged to a module of the Python package.
#[derive(Args, Debug)]
pub struct Forwarded {
    /// The module's arguments (`--help` for its own help).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, num_args = 0..)]
    args: Vec<String>,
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

#[derive(Args, Debug)]
struct SpectrumArgs {
    #[command(flatten)]
    leaf: LeafArgs,
    /// Side facing the light: adaxial (face), abaxial (back) or both.
    #[arg(long, value_enum, default_value = "adaxial")]
    side: SideArg,
    /// Wavelengths in nm: START:END:STEP (END included) or a list 450,550,680; at
    /// most 100000. Default: the model's grid (400:700:5 for abm97).
    #[arg(long, value_name = "NM", value_parser = parse_wavelengths, allow_hyphen_values = true)]
    wavelengths: Option<Wavelengths>,
    /// Nominal angle of incidence from the normal, degrees, in [0, 90).
    #[arg(long, value_name = "DEG", default_value = "8", value_parser = parse_incidence, allow_hyphen_values = true)]
    incidence: f64,
    /// Light source.
    #[arg(long, value_enum, default_value = "disk")]
    source: SourceArg,
    /// Exactly N rays per side and wavelength (an integer from 1 to 10^12; at most
    /// 10^13 in all) instead of adaptive precision.
    #[arg(long, value_name = "N", value_parser = parse_rays, allow_hyphen_values = true, conflicts_with = "tolerance")]
    rays: Option<u64>,
    /// Wanted 95% half-width of every value (adaptive precision; default 0.001, from
    /// 1e-6 to 0.5): rays are shot in batches until 1.96 standard errors of every
    /// reflectance, transmittance and absorptance are below T, at most
    /// ceil(1.96^2 / (4 T^2)) rays per value (spec 3.1; 960,400 for 0.001, the paper's
    /// 10^6).
    #[arg(long, value_name = "T", value_parser = parse_tolerance, allow_hyphen_values = true)]
    tolerance: Option<f64>,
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
    /// noise; off, walks run until they leave the leaf). Only with the white
    /// estimator.
    #[arg(long)]
    no_roulette: bool,
    #[command(flatten)]
    run: RunArgs,
    #[command(flatten)]
    output: OutputArgs,
}

/// A failure the CLI reports, each in one line.
#[derive(Debug)]
pub enum Failure {
    /// Bad input: exit code 2.
    Input(String),
    /// Something else went wrong at run time: exit code 1.
    Runtime(String),
    /// A result the core cannot vouch for: exit code 3.
    Internal(String),
    /// Stopped by SIGINT or SIGTERM: exit code 130 or 143.
    Interrupted,
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        match e {
            Error::Cancelled => Failure::Interrupted,
            Error::Internal(_) => Failure::Internal(e.to_string()),
            e => Failure::Input(e.to_string()),
        }
    }
}

fn spectrum(a: SpectrumArgs) -> Result<(), Failure> {
    let leaf = a.leaf.load()?;
    let options = MeasureOptions {
        sides: Some(a.side.sides()),
        wavelengths_nm: a.wavelengths.map(|w| w.0),
        incidence_deg: Some(a.incidence),
        source: Some(a.source.source()),
        rays: a.rays,
        tolerance: a.tolerance,
        seed: Some(a.run.seed),
        estimator: a.estimator.map(|e| match e {
            EstimatorArg::Analog => Estimator::Analog,
            EstimatorArg::White => Estimator::White,
            EstimatorArg::Exact => Estimator::Exact,
        }),
        roulette: a.no_roulette.then_some(false),
        grid: a.grid,
    };
    let m = options.resolve(&leaf).map_err(args::as_options)?;
    let (table_out, print_table) =
        output::table_destination(a.output.out.as_deref(), a.output.plot.is_some());
    let files = output::check_all(&[
        ("--out", table_out, None),
        ("--plot", a.output.plot.as_deref(), Some("png")),
    ])?;
    let total = m.provenance.rays * (m.request.sides.len() * m.request.wavelengths_nm.len()) as u64;
    let started = Instant::now();
    let spectrum = session::with_control(a.run.threads, total, |control| {
        m.instrument.measure(&leaf, &m.request, control)
    })?;
    spectrum.check_finite()?;
    if m.request.tolerance.is_some()
        && m.request.estimator != Estimator::Exact
        && std::io::stderr().is_terminal()
    {
        let used = spectrum.sides.iter().flat_map(|s| s.rays.iter().copied());
        let (lo, hi) = used.fold((u64::MAX, 0), |(lo, hi), n| (lo.min(n), hi.max(n)));
        eprintln!(
            "phyllo: {lo} to {hi} rays per value ({} walks, {:.2} s, estimator {})",
            spectrum.total_rays(),
            started.elapsed().as_secs_f64(),
            m.request.estimator.name()
        );
    }
    let json = spectrum.to_json(&leaf.to_json(), &m.provenance);
    if let Some(png) = &files[1] {
        output::plot("spectrum", &json, png)?;
    }
    let text = match a.output.format {
        args::Format::Csv => spectrum.to_csv(),
        args::Format::Json => phyllo_core::measurement::pretty(&json),
    };
    output::emit_table(&text, files[0].as_ref(), print_table)
}

fn list_presets() -> Result<(), Failure> {
    println!("name,model,source");
    for p in presets::PRESETS {
        println!("{},{},\"{}\"", p.name, p.model, p.source);
    }
    Ok(())
}

/// clap's error as one line (its message without the usage block).
fn one_line(e: &clap::Error) -> String {
    let rendered = e.render().to_string();
    let line = rendered
        .lines()
        .take_while(|l| !l.trim().is_empty() && !l.starts_with("Usage:"))
        .map(str::trim)
        .collect::<Vec<_>>()
        .join(" ");
    let line = line.trim_start_matches("error: ");
    // A value parser's own message ("invalid seed: ...") stands alone, naming the
    // option as the user typed it.
    let flag = e
        .get(clap::error::ContextKind::InvalidArg)
        .map(|a| a.to_string())
        .and_then(|a| a.split_whitespace().next().map(str::to_string));
    match (line.split_once(": invalid "), flag) {
        (Some((_, own)), Some(flag)) if line.starts_with("invalid value") => {
            let rest = own.split_once(':').map_or(own, |(_, r)| r);
            format!("invalid {flag}:{rest}")
        }
        (Some((_, own)), None) if line.starts_with("invalid value") => format!("invalid {own}"),
        _ => line.to_string(),
    }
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
            eprintln!("phyllo: {}", one_line(&e));
            return ExitCode::from(2);
        }
    };
    session::install();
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
        Command::Canopy(a) => return output::forward("phyllo.canopy", &a.args),
        Command::Serve(a) => return output::forward("phyllo.serve", &a.args),
        Command::Invert(a) => return output::forward("phyllo.invert", &a.args),
        Command::Compare(a) => return output::forward("phyllo.compare", &a.args),
        Command::Lut(a) => return output::forward("phyllo.lut", &a.args),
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
        Err(Failure::Internal(m)) => {
            eprintln!("phyllo: {m}");
            ExitCode::from(3)
        }
        Err(Failure::Interrupted) => {
            eprintln!("phyllo: interrupted; nothing written");
            ExitCode::from(session::exit_status())
        }
    }
}
