//! `phyllo gonio`: BRDF and BTDF with the virtual goniophotometer (spec 3.2), as CSV
//! (one row per patch) or JSON (one object per side, wavelength and incidence, with
//! `brdf[i][j]` the patch between polar edges i, i+1 and azimuth edges j, j+1).

use crate::{
    load_leaf, output, parse_incidence, parse_rays, parse_threads, parse_wavelengths, Failure,
    Format, LeafArgs, Progress, SideArg, SourceArg, Wavelengths,
};
use clap::Args;
use phyllo_core::goniophotometer::{Bdf, Goniophotometer, Patches};
use phyllo_core::{Control, Leaf, Request, Side, Source};
use serde_json::{json, Value};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct GonioArgs {
    #[command(flatten)]
    leaf: LeafArgs,
    /// Side facing the light: adaxial (face), abaxial (back) or both.
    #[arg(long, value_enum, default_value = "adaxial")]
    side: SideArg,
    /// Wavelength in nm (or a list 450,550,680, or START:END:STEP), each measured
    /// separately.
    #[arg(long, visible_alias = "wavelengths", value_name = "NM", default_value = "550", value_parser = parse_wavelengths, allow_hyphen_values = true)]
    wavelength: Wavelengths,
    /// Angles of incidence from the normal, degrees, each in [0, 90): one or a list
    /// 15,30,45 (the paper's Figure 7).
    #[arg(long, value_name = "DEG[,DEG...]", default_value = "15,30,45", value_parser = parse_incidences, allow_hyphen_values = true)]
    incidence: Incidences,
    /// Azimuth of the source, degrees; patches at azimuth 0 look back at the source
    /// when it is 0 (the default), azimuth increasing counter-clockwise seen from
    /// above the illuminated side.
    #[arg(long, value_name = "DEG", default_value = "0", value_parser = parse_azimuth, allow_hyphen_values = true)]
    azimuth: f64,
    /// Light source: a collimated beam (default) or the spectrophotometer's disk
    /// emitter (rays spread ~15 degrees around the nominal direction).
    #[arg(long, value_enum, default_value = "collimated")]
    source: SourceArg,
    /// Collector division THETAxPHI: THETA polar bands over the whole sphere (even;
    /// half per hemisphere, 90/(THETA/2) degrees each) and PHI azimuth bins.
    #[arg(long, value_name = "THETAxPHI", default_value = "20x40", value_parser = parse_patches, allow_hyphen_values = true)]
    patches: Patches,
    /// Rays per side, wavelength and incidence (integer >= 1); the paper's Figure 7
    /// uses 10^7.
    #[arg(long, value_name = "N", default_value = "1000000", value_parser = parse_rays, allow_hyphen_values = true)]
    rays: u64,
    /// Seed of the random streams: the same seed gives the same numbers on any number
    /// of threads.
    #[arg(long, value_name = "S", default_value = "0")]
    seed: u64,
    /// Worker threads (integer >= 1); default all cores.
    #[arg(long, value_name = "N", value_parser = parse_threads, allow_hyphen_values = true)]
    threads: Option<usize>,
    /// Output format: csv (one row per patch) or json.
    #[arg(long, value_enum, default_value = "csv")]
    format: Format,
    /// Write the output to FILE instead of standard output.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Also draw BRDF (top) and BTDF (bottom) in the plane of incidence, as polar
    /// curves per incidence (the paper's Figure 7), to FILE.png; needs the phyllo
    /// Python package with matplotlib.
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
}

/// Parsed angles of incidence.
#[derive(Debug, Clone)]
pub struct Incidences(pub Vec<f64>);

fn parse_incidences(s: &str) -> Result<Incidences, String> {
    let v = s
        .split(',')
        .map(parse_incidence)
        .collect::<Result<Vec<f64>, String>>()?;
    Ok(Incidences(v))
}

fn parse_azimuth(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!(
            "invalid azimuth_deg: {s:?} (allowed: a finite number of degrees)"
        )),
    }
}

fn parse_patches(s: &str) -> Result<Patches, String> {
    Patches::parse(s).map_err(|e| e.to_string())
}

pub(crate) fn sides(a: SideArg) -> Vec<Side> {
    match a {
        SideArg::Adaxial => vec![Side::Adaxial],
        SideArg::Abaxial => vec![Side::Abaxial],
        SideArg::Both => vec![Side::Adaxial, Side::Abaxial],
    }
}

pub(crate) fn source(a: SourceArg) -> Source {
    match a {
        SourceArg::Disk => Source::Disk,
        SourceArg::Collimated => Source::Collimated,
    }
}

/// A row-major patch array as rows of the JSON (`[i][j]`).
fn rows(f: &[f64], phi: usize) -> Value {
    Value::Array(f.chunks(phi).map(|r| json!(r)).collect())
}

/// The `instrument` object of a goniophotometer result.
pub fn instrument_json(g: &Goniophotometer, rays: u64, seed: u64) -> Value {
    json!({
        "name": "goniophotometer",
        "source": g.source.name(),
        "incidence_deg": g.incidence_deg,
        "azimuth_deg": g.azimuth_deg,
        "patches": [g.patches.theta, g.patches.phi],
        "rays": rays,
        "seed": seed,
        "estimator": "analog",
    })
}

/// The JSON object of `phyllo gonio --format json`.
pub fn gonio_json(leaf: &Leaf, g: &Goniophotometer, rays: u64, seed: u64, bdfs: &[Bdf]) -> Value {
    let results: Vec<Value> = bdfs
        .iter()
        .map(|b| {
            let p = &b.patches;
            let omega: Vec<f64> = (0..p.per_hemisphere())
                .map(|i| p.projected_solid_angle_sr(i))
                .collect();
            json!({
                "incidence_deg": b.incidence_deg,
                "side": b.side.name(),
                "wavelength_nm": b.wavelength_nm,
                "theta_edges_deg": p.theta_edges_deg(),
                "phi_edges_deg": p.phi_edges_deg(),
                "projected_solid_angle_sr": omega,
                "brdf": rows(&b.brdf, p.phi),
                "brdf_se": rows(&b.brdf_se, p.phi),
                "btdf": rows(&b.btdf, p.phi),
                "btdf_se": rows(&b.btdf_se, p.phi),
                "reflectance": b.reflectance.value,
                "reflectance_se": b.reflectance.se,
                "transmittance": b.transmittance.value,
                "transmittance_se": b.transmittance.se,
                "absorptance": b.absorptance.value,
                "rays": b.rays,
                "events": b.events,
            })
        })
        .collect();
    json!({
        "leaf": leaf.to_json(),
        "instrument": instrument_json(g, rays, seed),
        "results": results,
    })
}

/// The CSV columns of `phyllo gonio`.
pub const CSV_HEADER: &str = "incidence_deg,side,wavelength_nm,hemisphere,theta_lo_deg,theta_hi_deg,phi_lo_deg,phi_hi_deg,bdf,bdf_se";

/// The CSV of `phyllo gonio`: one row per patch, reflection hemisphere (BRDF) first.
pub fn gonio_csv(bdfs: &[Bdf]) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for b in bdfs {
        let p = &b.patches;
        let th = p.theta_edges_deg();
        let ph = p.phi_edges_deg();
        for (hemisphere, f, se) in [
            ("reflection", &b.brdf, &b.brdf_se),
            ("transmission", &b.btdf, &b.btdf_se),
        ] {
            for (k, (v, e)) in f.iter().zip(se.iter()).enumerate() {
                let (i, j) = (k / p.phi, k % p.phi);
                out.push_str(&format!(
                    "{},{},{},{hemisphere},{},{},{},{},{v},{e}\n",
                    b.incidence_deg,
                    b.side.name(),
                    b.wavelength_nm,
                    th[i],
                    th[i + 1],
                    ph[j],
                    ph[j + 1],
                ));
            }
        }
    }
    out
}

/// Run the goniophotometer with a progress bar.
pub fn measure(
    leaf: &Leaf,
    g: &Goniophotometer,
    request: &Request,
    threads: Option<usize>,
) -> Result<Vec<Bdf>, Failure> {
    let total = request.rays
        * (request.sides.len() * request.wavelengths_nm.len() * g.incidence_deg.len()) as u64;
    let progress = Progress::new(total);
    let report = |n: u64| progress.inc(n);
    let control = Control {
        threads,
        progress: Some(&report),
        cancel: None,
    };
    let out = g.measure(leaf, request, &control);
    progress.finish();
    Ok(out?)
}

/// `phyllo gonio`.
pub fn run(a: GonioArgs) -> Result<(), Failure> {
    let leaf = load_leaf(&a.leaf)?;
    let wavelengths = a.wavelength.0;
    for &w in &wavelengths {
        leaf.stack(w)?; // every wavelength checked before any work
    }
    let g = Goniophotometer::new(source(a.source), a.incidence.0, a.azimuth, a.patches)?;
    let request = Request::new(sides(a.side), wavelengths, a.rays, a.seed);
    output::check_writable(a.out.as_deref())?;
    output::check_writable(a.plot.as_deref())?;
    let bdfs = measure(&leaf, &g, &request, a.threads)?;
    let json = gonio_json(&leaf, &g, a.rays, a.seed, &bdfs);
    if let Some(png) = &a.plot {
        output::plot("gonio", &json, png)?;
        eprintln!("wrote {}", png.display());
    }
    let text = match a.format {
        Format::Csv => gonio_csv(&bdfs),
        Format::Json => serde_json::to_string_pretty(&json).expect("json") + "\n",
    };
    output::emit(&text, a.out.as_deref())
}
