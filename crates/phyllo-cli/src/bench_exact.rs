//! The exact solver's benchmark: the soybean-0219 ABM-B spectrum 400-2500 nm
//! every 5 nm (421 wavelengths) and the soybean abm97 spectrum 400-700 nm every 1 nm
//! (301 wavelengths), each timed cold (the first call in the process, building the
//! lobe tables) and warm, with the actual error against a much finer grid and the
//! error estimate the solver reports.

use crate::Failure;
use phyllo_core::{
    presets, Control, Estimator, Leaf, Request, Side, Source, Spectrophotometer, Spectrum,
};
use std::time::Instant;

/// The goal for each spectrum on 2 cores, seconds.
pub const GOAL_S: f64 = 0.050;

fn run(
    leaf: &Leaf,
    source: Source,
    sides: &[Side],
    wavelengths: &[f64],
    grid: Option<usize>,
) -> Result<(Spectrum, f64), Failure> {
    let sp = Spectrophotometer::new(source, 8.0)?;
    let mut req =
        Request::new(sides.to_vec(), wavelengths.to_vec(), 1, 0).with_estimator(Estimator::Exact);
    req.grid = grid;
    let t0 = Instant::now();
    let s = sp.measure(leaf, &req, &Control::default())?;
    Ok((s, t0.elapsed().as_secs_f64()))
}

/// Largest |difference| of R and T between two spectra, and the largest reported
/// standard error of the first.
fn errors(a: &Spectrum, reference: &Spectrum) -> (f64, f64) {
    let mut err: f64 = 0.0;
    let mut se: f64 = 0.0;
    for (x, y) in a.sides.iter().zip(&reference.sides) {
        for i in 0..x.reflectance.len() {
            err = err
                .max((x.reflectance[i] - y.reflectance[i]).abs())
                .max((x.transmittance[i] - y.transmittance[i]).abs());
            se = se.max(x.reflectance_se[i]).max(x.transmittance_se[i]);
        }
    }
    (err, se)
}

/// One row: preset, label, wavelengths, source, sides, reference grid.
type Run<'a> = (&'a str, &'a str, &'a [f64], Source, &'a [Side], usize);

/// The benchmark section, as Markdown.
pub fn section(quick: bool) -> Result<String, Failure> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut md = format!(
        "\n## Exact solver\n\n\
         `phyllo spectrum --estimator exact` on {cores} threads, disk emitter at 8 degrees \
         (the default) unless stated; every value extrapolated from three nested grids of \
         N, N/2 and N/4 cells (N = grid). Cold: the first call in the process (it builds \
         the lobe tables, cached for the process after); warm: the median of 5 later \
         calls. Actual error: the largest |difference| of any R or T from the same solver \
         on a much finer grid; reported: the largest standard error it reports (the change \
         between N and N/2, conservative by design). Goal: each soybean spectrum under \
         {:.0} ms on 2 cores at an accuracy better than 1e-4.\n\n\
         | spectrum | grid | cold ms | warm ms | actual error | reported error | reference grid |\n\
         |---|---|---|---|---|---|---|\n",
        GOAL_S * 1e3
    );
    let step_abmb = if quick { 100.0 } else { 5.0 };
    let step_abm97 = if quick { 20.0 } else { 1.0 };
    let abmb: Vec<f64> = (0..)
        .map(|i| 400.0 + step_abmb * i as f64)
        .take_while(|&w| w <= 2500.0)
        .collect();
    let abm97: Vec<f64> = (0..)
        .map(|i| 400.0 + step_abm97 * i as f64)
        .take_while(|&w| w <= 700.0)
        .collect();
    let adaxial = [Side::Adaxial];
    let both = [Side::Adaxial, Side::Abaxial];
    let runs: [Run; 5] = [
        (
            "soybean-0219",
            "abmb, 400-2500 nm every 5 nm, adaxial",
            &abmb,
            Source::Disk,
            &adaxial,
            128,
        ),
        (
            "soybean-0219",
            "abmb, the same, collimated",
            &abmb,
            Source::Collimated,
            &adaxial,
            128,
        ),
        (
            "soybean-0219",
            "abmb, the same, both sides",
            &abmb,
            Source::Disk,
            &both,
            128,
        ),
        (
            "soybean-1997",
            "abm97, 400-700 nm every 1 nm, adaxial",
            &abm97,
            Source::Disk,
            &adaxial,
            256,
        ),
        (
            "soybean-1997",
            "abm97, the same, both sides",
            &abm97,
            Source::Disk,
            &both,
            256,
        ),
    ];
    for (preset, label, wl, source, sides, reference_grid) in runs {
        let leaf = presets::preset(preset)?;
        let (first, cold) = run(&leaf, source, sides, wl, None)?;
        let mut warm: Vec<f64> = (0..5)
            .map(|_| run(&leaf, source, sides, wl, None).map(|r| r.1))
            .collect::<Result<_, _>>()?;
        warm.sort_by(f64::total_cmp);
        let reference_grid = if quick { 128 } else { reference_grid };
        let (reference, _) = run(&leaf, source, sides, wl, Some(reference_grid))?;
        let (err, se) = errors(&first, &reference);
        md.push_str(&format!(
            "| {preset}, {label} ({} wavelengths) | {} | {:.1} | **{:.1}** | {err:.1e} | {se:.1e} | {reference_grid} |\n",
            wl.len(),
            leaf.exact_settings().grid,
            cold * 1e3,
            warm[2] * 1e3,
        ));
    }
    md.push_str(&leaves(quick, &abmb)?);
    Ok(md)
}

/// Many leaves on one prepared geometry (`exact::Prepared`), as look-up tables and
/// inversions solve them, against a fresh solve of each: soybean-0219 leaves whose
/// pigments and thickness vary, both sides, at `wavelengths`.
fn leaves(quick: bool, wavelengths: &[f64]) -> Result<String, Failure> {
    let n = if quick { 4 } else { 100 };
    let Leaf::Abmb(base) = presets::preset("soybean-0219")? else {
        unreachable!("soybean-0219 is an ABM-B leaf")
    };
    let leaves: Vec<Leaf> = (0..n)
        .map(|i| {
            // Pigments from 0.2 to 2 times the sample's, thickness 0.7 to 1.4 times.
            let x = i as f64 / (n - 1).max(1) as f64;
            let y = (i * 37 % n) as f64 / (n - 1).max(1) as f64;
            let mut p = base.clone();
            let pigments = 0.2 + 1.8 * x;
            p.chlorophyll_a_g_cm3 *= pigments;
            p.chlorophyll_b_g_cm3 *= pigments;
            p.carotenoids_g_cm3 *= pigments;
            p.thickness_m *= 0.7 + 0.7 * y;
            Leaf::Abmb(p)
        })
        .collect();
    let sp = Spectrophotometer::new(Source::Disk, 8.0)?;
    let sides = [Side::Adaxial, Side::Abaxial];
    let control = Control::default();
    let req =
        Request::new(sides.to_vec(), wavelengths.to_vec(), 1, 0).with_estimator(Estimator::Exact);
    let t0 = Instant::now();
    let fresh: Vec<Spectrum> = leaves
        .iter()
        .map(|l| sp.measure(l, &req, &control))
        .collect::<Result<_, _>>()?;
    let fresh_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let prepared = phyllo_core::exact::Prepared::new(
        &leaves[0],
        sp.emitter(),
        &sides,
        wavelengths,
        None,
        &control,
    )?;
    let prepare_s = t0.elapsed().as_secs_f64();
    let reused: Vec<Spectrum> = leaves
        .iter()
        .map(|l| prepared.spectrum(l, &control))
        .collect::<Result<_, _>>()?;
    let reused_s = t0.elapsed().as_secs_f64() - prepare_s;
    let same = fresh == reused;
    Ok(format!(
        "\n{n} soybean-0219 leaves (pigments 0.2-2x, thickness 0.7-1.4x), both sides, {} \
         wavelengths: a fresh solve of each {:.1} ms per leaf; one prepared geometry \
         (`exact::Prepared`, {:.1} ms once) then {:.1} ms per leaf ({:.1}x); results \
         identical: {same}.\n",
        wavelengths.len(),
        fresh_s * 1e3 / n as f64,
        prepare_s * 1e3,
        reused_s * 1e3 / n as f64,
        fresh_s / reused_s,
    ))
}
