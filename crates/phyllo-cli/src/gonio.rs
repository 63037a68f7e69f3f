//! `phyllo gonio`: BRDF and BTDF with the virtual goniophotometer (spec 3.2), as CSV
//! (one row per patch) or JSON (one object per side, wavelength and incidence, with
//! `brdf[i][j]` the patch between polar edges i, i+1 and azimuth edges j, j+1).

use crate::args::{
    parse_incidence, parse_rays, parse_wavelengths, Format, LeafArgs, OutputArgs, RunArgs, SideArg,
    SourceArg, Wavelengths,
};
use crate::{output, session, Failure};
use clap::Args;
use phyllo_core::goniophotometer::{Bdf, Goniophotometer, Patches};
use phyllo_core::{Leaf, Request};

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
    #[command(flatten)]
    run: RunArgs,
    /// CSV has one row per patch; --plot draws BRDF (top) and BTDF (bottom) in the
    /// plane of incidence, as polar curves per incidence (the paper's Figure 7).
    #[command(flatten)]
    output: OutputArgs,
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

/// Run the goniophotometer with a progress bar.
pub fn measure(
    leaf: &Leaf,
    g: &Goniophotometer,
    request: &Request,
    threads: Option<usize>,
) -> Result<Vec<Bdf>, Failure> {
    let total = request.rays
        * (request.sides.len() * request.wavelengths_nm.len() * g.incidence_deg.len()) as u64;
    session::with_control(threads, total, |control| g.measure(leaf, request, control))
}

/// `phyllo gonio`.
pub fn run(a: GonioArgs) -> Result<(), Failure> {
    let leaf = a.leaf.load()?;
    let wavelengths = a.wavelength.0;
    for &w in &wavelengths {
        leaf.stack(w)?; // every wavelength checked before any work
    }
    let g = Goniophotometer::new(a.source.source(), a.incidence.0, a.azimuth, a.patches)?;
    let request = Request::new(a.side.sides(), wavelengths, a.rays, a.run.seed);
    request.validate().map_err(crate::args::as_options)?;
    let (table_out, print_table) =
        output::table_destination(a.output.out.as_deref(), a.output.plot.is_some());
    let files = output::check_all(&[
        ("--out", table_out, None),
        ("--plot", a.output.plot.as_deref(), Some("png")),
    ])?;
    let bdfs = measure(&leaf, &g, &request, a.run.threads)?;
    let json = phyllo_core::records::bdf_json(&leaf, &g, a.rays, a.run.seed, &bdfs);
    if let Some(png) = &files[1] {
        output::plot("gonio", &json, png)?;
    }
    let text = match a.output.format {
        Format::Csv => phyllo_core::records::bdf_csv(&json)?,
        Format::Json => phyllo_core::measurement::pretty(&json),
    };
    output::emit_table(&text, files[0].as_ref(), print_table)
}
