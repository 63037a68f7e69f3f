//! `phyllo interactions`: the histogram of interface visits per ray (spec 3.3, the
//! paper's Figure 8) for the spectrophotometer's rays, per side and wavelength, with
//! the mean and the shares of rays reflected, transmitted and absorbed.

use crate::gonio::{sides, source};
use crate::{
    load_leaf, output, parse_incidence, parse_rays, parse_threads, parse_wavelengths, Failure,
    Format, LeafArgs, Progress, SideArg, SourceArg, Wavelengths,
};
use clap::Args;
use phyllo_core::interactions::{check_max_events, interactions, Histogram};
use phyllo_core::{Control, Leaf, Request, Spectrophotometer};
use serde_json::{json, Value};
use std::path::PathBuf;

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
    /// Seed of the random streams: the same seed gives the same numbers on any number
    /// of threads.
    #[arg(long, value_name = "S", default_value = "0")]
    seed: u64,
    /// Worker threads (integer >= 1); default all cores.
    #[arg(long, value_name = "N", value_parser = parse_threads, allow_hyphen_values = true)]
    threads: Option<usize>,
    /// Output format: csv (one row per side and wavelength) or json.
    #[arg(long, value_enum, default_value = "csv")]
    format: Format,
    /// Write the output to FILE instead of standard output.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Also draw the histograms (the paper's Figure 8: all bins, and a zoom on the
    /// frequent ones) to FILE.png; needs the phyllo Python package with matplotlib.
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
}

fn parse_max_events(s: &str) -> Result<u32, String> {
    let bad = || format!("invalid max_events: {s} (allowed: an integer from 1 to 1000000)");
    let n: u32 = s.trim().parse().map_err(|_| bad())?;
    check_max_events(n).map_err(|_| bad())
}

/// The JSON object of `phyllo interactions --format json`.
pub fn interactions_json(
    leaf: &Leaf,
    sp: &Spectrophotometer,
    rays: u64,
    seed: u64,
    max_events: u32,
    hist: &[Histogram],
) -> Value {
    let results: Vec<Value> = hist
        .iter()
        .map(|h| {
            let (m, r, t, a) = (
                h.mean(),
                h.reflectance(),
                h.transmittance(),
                h.absorptance(),
            );
            json!({
                "side": h.side.name(),
                "wavelength_nm": h.wavelength_nm,
                "rays": h.rays,
                "counts": h.counts,
                "overflow": h.overflow,
                "mean": m.value,
                "mean_se": m.se,
                "mode": h.mode(),
                "max_seen": h.max_seen,
                "reflected": r.value,
                "reflected_se": r.se,
                "transmitted": t.value,
                "transmitted_se": t.se,
                "absorbed": a.value,
                "absorbed_se": a.se,
            })
        })
        .collect();
    json!({
        "leaf": leaf.to_json(),
        "instrument": {
            "name": "spectrophotometer",
            "source": sp.source.name(),
            "incidence_deg": sp.incidence_deg,
            "rays": rays,
            "seed": seed,
            "estimator": "analog",
            "max_events": max_events,
        },
        "results": results,
    })
}

/// The CSV of `phyllo interactions`: one row per side and wavelength, the summary
/// columns then the rays with 0, 1, ..., max_events visits (`n_0` ...) and above.
pub fn interactions_csv(hist: &[Histogram]) -> String {
    let max = hist.first().map_or(0, |h| h.max_events());
    let mut out = String::from(
        "side,wavelength_nm,rays,mean,mean_se,mode,max_seen,reflected,reflected_se,transmitted,transmitted_se,absorbed,absorbed_se",
    );
    for n in 0..=max {
        out.push_str(&format!(",n_{n}"));
    }
    out.push_str(&format!(",n_over_{max}\n"));
    for h in hist {
        let (m, r, t, a) = (
            h.mean(),
            h.reflectance(),
            h.transmittance(),
            h.absorptance(),
        );
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            h.side.name(),
            h.wavelength_nm,
            h.rays,
            m.value,
            m.se,
            h.mode(),
            h.max_seen,
            r.value,
            r.se,
            t.value,
            t.se,
            a.value,
            a.se
        ));
        for c in &h.counts {
            out.push_str(&format!(",{c}"));
        }
        out.push_str(&format!(",{}\n", h.overflow));
    }
    out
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
    let progress = Progress::new(total);
    let report = |n: u64| progress.inc(n);
    let control = Control {
        threads,
        progress: Some(&report),
        cancel: None,
    };
    let out = interactions(sp, leaf, request, max_events, &control);
    progress.finish();
    Ok(out?)
}

/// `phyllo interactions`.
pub fn run(a: InteractionsArgs) -> Result<(), Failure> {
    let leaf = load_leaf(&a.leaf)?;
    let wavelengths = match a.wavelengths {
        Some(w) => w.0,
        None => leaf.default_wavelengths_nm(),
    };
    for &w in &wavelengths {
        leaf.stack(w)?; // every wavelength checked before any work
    }
    let sp = Spectrophotometer::new(source(a.source), a.incidence)?;
    let request = Request::new(sides(a.side), wavelengths, a.rays, a.seed);
    output::check_writable(a.out.as_deref())?;
    output::check_writable(a.plot.as_deref())?;
    let hist = measure(&leaf, &sp, &request, a.max_events, a.threads)?;
    let json = interactions_json(&leaf, &sp, a.rays, a.seed, a.max_events, &hist);
    if let Some(png) = &a.plot {
        output::plot("interactions", &json, png)?;
        eprintln!("wrote {}", png.display());
    }
    let text = match a.format {
        Format::Csv => interactions_csv(&hist),
        Format::Json => serde_json::to_string_pretty(&json).expect("json") + "\n",
    };
    output::emit(&text, a.out.as_deref())
}
