//! The ABM-B benchmark: the soybean-0219 spectrum, 400-2500 nm every 5 nm
//! (421 wavelengths), 10^5 rays each, adaxial side at 8 degrees, analog estimator: the
//! workload the authors' reference program takes 52.7 s for on one core.

use crate::Failure;
use phyllo_core::{presets, Control, Request, Side, Source, Spectrophotometer};
use std::time::Instant;

/// What the authors' program takes for the workload on one core, seconds.
pub const REFERENCE_ONE_CORE_S: f64 = 52.7;

/// The goal on 2 cores: 20 times faster, seconds.
pub const GOAL_S: f64 = 2.6;

/// The benchmark section, as Markdown.
pub fn section(quick: bool) -> Result<String, Failure> {
    let rays: u64 = if quick { 2_000 } else { 100_000 };
    let leaf = presets::preset("soybean-0219")?;
    let wavelengths = leaf.default_wavelengths_nm();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut md = format!(
        "\n## ABM-B spectrum, 400-2500 nm\n\n\
         soybean-0219 (ABM-B), adaxial, 8 degrees, {} wavelengths x {rays} rays, analog \
         estimator. The authors' reference program takes {REFERENCE_ONE_CORE_S} s for this on \
         one core (collimated); goal: under {GOAL_S} s on 2 cores.\n\n\
         | command | threads | seconds | rays/s | events/s | events per ray | vs reference (1 core) |\n\
         |---|---|---|---|---|---|---|\n",
        wavelengths.len()
    );
    let command = format!("`phyllo spectrum --preset soybean-0219 --rays {rays}`");
    let runs = [
        (Source::Disk, cores, command.as_str(), false),
        (
            Source::Collimated,
            cores,
            "`... --source collimated` (the reference's beam)",
            false,
        ),
        (
            Source::Collimated,
            1,
            "`... --source collimated --threads 1`",
            false,
        ),
        (
            Source::Collimated,
            cores,
            "the same, collimated, with the one-ray walk (before the lanes)",
            true,
        ),
    ];
    let mut times = Vec::new();
    for (source, threads, label, one_ray) in runs {
        let sp = Spectrophotometer::new(source, 8.0)?;
        let req = Request::new(vec![Side::Adaxial], wavelengths.clone(), rays, 1);
        let control = Control {
            threads: Some(threads),
            ..Default::default()
        };
        let t0 = Instant::now();
        let s = if one_ray {
            sp.measure_analog_one_ray(&leaf, &req, &control)?
        } else {
            sp.measure(&leaf, &req, &control)?
        };
        let dt = t0.elapsed().as_secs_f64();
        times.push(dt);
        let (n, ev) = (s.total_rays() as f64, s.total_events() as f64);
        md.push_str(&format!(
            "| {label} | {threads} | **{dt:.2}** | {:.3e} | {:.3e} | {:.2} | {:.1}x |\n",
            n / dt,
            ev / dt,
            ev / n,
            REFERENCE_ONE_CORE_S * (rays as f64 / 100_000.0) / dt
        ));
    }
    md.push_str(&format!(
        "\nThe lanes ([`phyllo_core::lanes`], {} rays in flight per block, {:?}) against the \
         one-ray walk, collimated, {cores} threads, in this run: **{:.1}x** faster.\n",
        phyllo_core::lanes::LANES,
        phyllo_core::lanes::Isa::best(),
        times[3] / times[1]
    ));
    md.push_str(&isa_rows(rays)?);
    Ok(md)
}

/// The collimated run on each instruction set this processor runs, forced with
/// `PHYLLO_ISA` in a child `phyllo spectrum` (the choice is made once per process),
/// side by side in this run.
fn isa_rows(rays: u64) -> Result<String, Failure> {
    use phyllo_core::lanes::{Isa, ISA_VAR};
    let exe = std::env::current_exe()
        .map_err(|e| phyllo_core::Error::parse(format!("cannot find this executable: {e}")))?;
    let mut rows = format!(
        "\nThe same collimated run as a child `phyllo spectrum` with `{ISA_VAR}` forcing each \
         instruction set this processor runs (process start-up included):\n\n\
         | {ISA_VAR} | seconds | vs portable |\n|---|---|---|\n"
    );
    let mut portable = None;
    for (name, isa) in [
        ("portable", Isa::Portable),
        ("avx2", Isa::Avx2),
        ("avx512", Isa::Avx512),
    ] {
        if !isa.available() {
            rows.push_str(&format!("| {name} | (not on this processor) | |\n"));
            continue;
        }
        let t0 = Instant::now();
        let status = std::process::Command::new(&exe)
            .args([
                "spectrum",
                "--preset",
                "soybean-0219",
                "--source",
                "collimated",
            ])
            .args(["--rays", &rays.to_string()])
            .env(ISA_VAR, name)
            .stdout(std::process::Stdio::null())
            .status()
            .map_err(|e| phyllo_core::Error::parse(format!("cannot run {}: {e}", exe.display())))?;
        let dt = t0.elapsed().as_secs_f64();
        if !status.success() {
            return Err(phyllo_core::Error::parse(format!("{ISA_VAR}={name} run failed")).into());
        }
        let base = *portable.get_or_insert(dt);
        rows.push_str(&format!("| {name} | **{dt:.2}** | {:.2}x |\n", base / dt));
    }
    Ok(rows)
}
