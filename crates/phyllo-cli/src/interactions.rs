//! `phyllo interactions`: the histogram of interface visits per ray (spec 3.3, the
//! paper's Figure 8) for the spectrophotometer's rays, per side and wavelength, with
//! the mean and the shares of rays reflected, transmitted and absorbed.

use crate::args::{
    parse_incidence, parse_rays, parse_wavelengths, Format, LeafArgs, OutputArgs, RunArgs, SideArg,
    SourceArg, Wavelengths,
};
use crate::{output, session, Failure};
use clap::Args;
use phyllo_core::interactions::{check_max_events, interactions, Histogram};
use phyllo_core::{Leaf, Request, Spectrophotometer};

#[derive(Args, Debug)]
pub struct InteractionsArgs {
    #[command(flatten)]
    leaf: LeafArgs,
    /// Side facing the light: adaxial (face), abaxial (back) or both.
    #[arg(long, value_enum, default_value = "adaxial")]
    side: SideArg,
    /// Wavelengths in nm: START:END:STEP (END included) or a list 450,550,680.
    /// Default: the model's grid (400:700:5 for abm97).
    #[arg(long, visible_alias = "wavelength", value_name = "NM", value_parser = parse_wavelengths, allow_hyphen_values = true)]
    wavelengths: Option<Wavelengths>,
    /// Nominal angle of incidence from the normal, degrees, in [0, 90).
    #[arg(long, value_name = "DEG", default_value = "8", value_parser = parse_incidence, allow_hyphen_values = true)]
    incidence: f64,
    /// Light source (the spectrophotometer's).
    #[arg(long, value_enum, default_value = "disk")]
    source: SourceArg,
    /// Rays per side and wavelength (integer >= 1); the paper's Figure 8 uses 10^4.
    #[arg(long, value_name = "N", default_value = "10000", value_parser = parse_rays, allow_hyphen_values = true)]
    rays: u64,
    /// Histogram bins 0..=N interface visits (rays with more are counted together).
    #[arg(long, value_name = "N", default_value = "50", value_parser = parse_max_events, allow_hyphen_values = true)]
    max_events: u32,
    #[command(flatten)]
    run: RunArgs,
    /// CSV has one row per side and wavelength; --plot draws the histograms (the
    /// paper's Figure 8: all bins, and a zoom on the frequent ones).
    #[command(flatten)]
    output: OutputArgs,
}

fn parse_max_events(s: &str) -> Result<u32, String> {
    let bad = || format!("invalid max_events: {s} (allowed: an integer from 1 to 1000000)");
    let n: u32 = s.trim().parse().map_err(|_| bad())?;
    check_max_events(n).map_err(|_| bad())
}

/// Run the histograms with a progress bar.
pub fn measure(
    leaf: &Leaf,
    sp: &Spectrophotometer,
    request: &Request,
    max_events: u32,
    threads: Option<usize>,
) -> Result<Vec<Histogram>, Failure> {
    let total = request.rays * (request.sides.len() * request.wavelengths_nm.len()) as u64;
    session::with_control(threads, total, |control| {
        interactions(sp, leaf, request, max_events, control)
    })
}

/// `phyllo interactions`.
pub fn run(a: InteractionsArgs) -> Result<(), Failure> {
    let leaf = a.leaf.load()?;
    let wavelengths = match a.wavelengths {
        Some(w) => w.0,
        None => leaf.default_wavelengths_nm(),
    };
    for &w in &wavelengths {
        leaf.stack(w)?; // every wavelength checked before any work
    }
    let sp = Spectrophotometer::new(a.source.source(), a.incidence)?;
    let request = Request::new(a.side.sides(), wavelengths, a.rays, a.run.seed);
    request.validate().map_err(crate::args::as_options)?;
    let (table_out, print_table) =
        output::table_destination(a.output.out.as_deref(), a.output.plot.is_some());
    let files = output::check_all(&[
        ("--out", table_out, None),
        ("--plot", a.output.plot.as_deref(), Some("png")),
    ])?;
    let hist = measure(&leaf, &sp, &request, a.max_events, a.run.threads)?;
    let json = phyllo_core::records::interactions_json(
        &leaf,
        &sp,
        a.rays,
        a.run.seed,
        a.max_events,
        &hist,
    );
    if let Some(png) = &files[1] {
        output::plot("interactions", &json, png)?;
    }
    let text = match a.output.format {
        Format::Csv => phyllo_core::records::interactions_csv(&json)?,
        Format::Json => phyllo_core::measurement::pretty(&json),
    };
    output::emit_table(&text, files[0].as_ref(), print_table)
}
