//! Building the tabulated BSDF from walks of a collimated beam, normalised to the
//! exact solver (see the module documentation of [`crate::bsdf`]).

use super::{check_increasing, lookup::integration_weights_sr, lookup::solid_angle_sr};
use crate::beer;
use crate::control::Control;
use crate::error::{check_range, Error, Result};
use crate::goniophotometer::PatchCounts;
use crate::measurement::{Estimator, Request};
use crate::models::Leaf;
use crate::patches::Patches;
use crate::rng::{stream, WalkRng};
use crate::schedule::{self, Plan};
use crate::source::{Side, Source};
use crate::spectrophotometer::Spectrophotometer;
use crate::stack::Stack;
use crate::vec3::Vec3;
use crate::walk::PathRecorder;
use crate::walk::{walk, AnalogAbsorption};

/// Key of the table's streams.
const TABLE_STREAM: u64 = 0x5441_424C; // "TABL"

/// Rays per block of the table's walks.
const TABLE_BLOCK: u64 = 4096;

/// The tabulated BSDF; layout row-major, see the field docs. Side index 0 is light on
/// the adaxial side, 1 on the abaxial side.
#[derive(Debug, Clone, PartialEq)]
pub struct BsdfTable {
    /// Tabulated wavelengths, nm, increasing.
    pub wavelengths_nm: Vec<f64>,
    /// Tabulated incidence angles (polar angle of `wi` from the normal of its side),
    /// degrees, increasing, in `[0, 90)`.
    pub incidence_deg: Vec<f64>,
    /// Exit patches: `patches.theta / 2` polar bands per hemisphere (0 = along the
    /// normal of the exit hemisphere) by `patches.phi` azimuth bins centred on
    /// multiples of `360 / phi` degrees from the forward direction (the azimuth of
    /// `-wi`: the specular direction for reflection, straight through for
    /// transmission).
    pub patches: Patches,
    /// BRDF, 1/sr, `[side][incidence][band][bin][wavelength]`: the value at each
    /// patch's centre (the walks' patch average, normalised with
    /// [`integration_weights_sr`]).
    pub brdf: Vec<f64>,
    /// BTDF, 1/sr, same layout.
    pub btdf: Vec<f64>,
    /// Density of sampled exits into the reflection hemisphere, 1/sr,
    /// `[side][incidence][band][bin]`.
    pub pdf_reflect: Vec<f64>,
    /// The same for the transmission hemisphere.
    pub pdf_transmit: Vec<f64>,
    /// Directional-hemispherical reflectance the BRDF integrates to,
    /// `[side][incidence][wavelength]`.
    pub reflectance: Vec<f64>,
    /// Transmittance the BTDF integrates to, same layout.
    pub transmittance: Vec<f64>,
    /// Walks behind each (side, incidence) (constant indices) or each (side,
    /// incidence, wavelength) (varying indices).
    pub rays: u64,
    /// The seed of the table's walks.
    pub seed: u64,
}

/// Counts per patch and weight sums per patch and wavelength of one (side, incidence,
/// wavelength) task, in the table's layout (see [`forward`]).
type PatchSums = (Vec<u64>, Vec<f64>);

/// Counts and weight sums of table walks.
struct BlockSums {
    /// The exits per patch, in the goniophotometer's collector frame.
    counts: PatchCounts,
    /// `[hemisphere (0 reflect, 1 transmit)][patch][wavelength]`: the weights
    /// `exp(-a L)` of the exits.
    sums: Vec<f64>,
}

/// Walk one block of a table from a collimated beam along `d0` onto `side`: counts per
/// exit patch, and with `a` (the medium's coefficients, 1/cm, per table wavelength)
/// the weights `exp(-a L)` of walks on the absorption-free `stack` without roulette;
/// without `a`, analog walks on `stack`.
fn table_block(
    stack: &Stack,
    side: Side,
    d0: Vec3,
    rays: u64,
    rng: &mut WalkRng,
    a: Option<&[f64]>,
    p: &Patches,
) -> BlockSums {
    let (np, nw) = (p.len(), a.map_or(0, |a| a.len()));
    let mut b = BlockSums {
        counts: PatchCounts::new(p),
        sums: vec![0.0; 2 * np * nw],
    };
    b.counts.rays = rays;
    for _ in 0..rays {
        let (o, path) = match a {
            Some(_) => {
                let mut rec = PathRecorder::new(0.0, false);
                let o = walk(stack, side, d0, rng, &mut rec);
                (o, rec.path_cm)
            }
            None => (walk(stack, side, d0, rng, &mut AnalogAbsorption), 0.0),
        };
        let hit = b.counts.count(p, side, o.exit, o.direction, o.events);
        if let (Some(a), Some((idx, transmitted))) = (a, hit) {
            let row = (usize::from(transmitted) * np + idx) * nw;
            for (s, &aj) in b.sums[row..row + nw].iter_mut().zip(a) {
                *s += beer::attenuation(aj, path);
            }
        }
    }
    b
}

/// The table's index of the goniophotometer's patch `idx`: the table measures azimuths
/// from the forward direction (that of `-wi`, the specular one), the goniophotometer
/// from the source, half a turn away. (For the abaxial side the turned-over collector
/// frame mirrors the azimuth as well, which the table's symmetrisation about the plane
/// of incidence absorbs.)
fn forward(p: &Patches, idx: usize) -> usize {
    let (i, j) = (idx / p.phi, idx % p.phi);
    i * p.phi + (j + p.phi / 2) % p.phi
}

/// Counts and sums of a block in the table's layout (`[hemisphere][patch]`, and
/// `[hemisphere][patch][wavelength]`).
fn in_table_layout(b: &BlockSums, p: &Patches) -> PatchSums {
    let np = p.len();
    let nw = b.sums.len() / (2 * np).max(1);
    let mut counts = vec![0; 2 * np];
    let mut sums = vec![0.0; b.sums.len()];
    for (h, c) in [&b.counts.reflected, &b.counts.transmitted]
        .iter()
        .enumerate()
    {
        for idx in 0..np {
            let t = h * np + forward(p, idx);
            counts[t] = c[idx];
            let from = (h * np + idx) * nw;
            sums[t * nw..(t + 1) * nw].copy_from_slice(&b.sums[from..from + nw]);
        }
    }
    (counts, sums)
}

/// The collimated beam at `incidence_deg` onto `side`, travelling toward `-x` (in the
/// illuminated side's frame).
fn beam(side: Side, incidence_deg: f64) -> Vec3 {
    let (s, c) = incidence_deg.to_radians().sin_cos();
    side.orient(Vec3::new(-s, 0.0, -c))
}

/// Run the blocks of one table task on the scheduler, on the streams keyed by `keys`,
/// and return its counts and sums in the table's layout.
fn table_task(
    control: &Control,
    rays: u64,
    keys: [u64; 4],
    seed: u64,
    p: &Patches,
    f: impl Fn(u64, &mut WalkRng) -> BlockSums + Sync,
) -> Result<PatchSums> {
    let plan = Plan {
        tasks: 1,
        rays,
        block_rays: TABLE_BLOCK,
        adaptive: false,
        progress_per_ray: 1,
    };
    let mut acc = schedule::run(
        control,
        plan,
        |_| None,
        |_, b, _| {
            let n = plan.rays_in(b);
            let mut rng = stream(seed, &[TABLE_STREAM, keys[0], keys[1], keys[2], keys[3], b]);
            f(n, &mut rng)
        },
        |acc: &mut Option<BlockSums>, b| match acc {
            None => *acc = Some(b),
            Some(a) => {
                a.counts.merge(&b.counts);
                a.sums.iter_mut().zip(&b.sums).for_each(|(x, y)| *x += y);
            }
        },
        |_, _| 0.0,
    )?;
    let b = acc[0].take().expect("at least one block");
    Ok(in_table_layout(&b, p))
}

impl BsdfTable {
    /// Measure the table of `leaf` at `wavelengths_nm` (increasing, in the data's
    /// range), `incidence_deg` (increasing, in `[0, 90)`), into `patches` (an even
    /// number of azimuth bins), with `rays` walks per (side, incidence) for models
    /// with constant indices, per (side, incidence, wavelength) otherwise.
    pub fn build(
        leaf: &Leaf,
        wavelengths_nm: &[f64],
        incidence_deg: &[f64],
        patches: Patches,
        rays: u64,
        seed: u64,
        control: &Control,
    ) -> Result<BsdfTable> {
        leaf.validate()?;
        check_increasing("wavelengths_nm", wavelengths_nm)?;
        check_increasing("incidence_deg", incidence_deg)?;
        for &a in incidence_deg {
            check_range("incidence_deg", a, 0.0, true, 90.0, false)?;
        }
        Patches::new(patches.theta, patches.phi)?;
        if !patches.phi.is_multiple_of(2) {
            return Err(Error::invalid(
                "patches",
                format!("{}x{}", patches.theta, patches.phi),
                "an even number of azimuth bins (the table is symmetric about the plane of incidence)",
            ));
        }
        if rays == 0 {
            return Err(Error::invalid("rays", 0, "a positive integer"));
        }
        let stacks = leaf.stacks(wavelengths_nm)?;
        let (nw, ni, np) = (wavelengths_nm.len(), incidence_deg.len(), patches.len());
        let sides = [Side::Adaxial, Side::Abaxial];
        let mut t = BsdfTable {
            wavelengths_nm: wavelengths_nm.to_vec(),
            incidence_deg: incidence_deg.to_vec(),
            patches,
            brdf: vec![0.0; 2 * ni * np * nw],
            btdf: vec![0.0; 2 * ni * np * nw],
            pdf_reflect: vec![0.0; 2 * ni * np],
            pdf_transmit: vec![0.0; 2 * ni * np],
            reflectance: vec![0.0; 2 * ni * nw],
            transmittance: vec![0.0; 2 * ni * nw],
            rays,
            seed,
        };
        let white = leaf.indices_constant();
        let geometry_a = if white {
            Some(crate::estimator::white_geometry(leaf, wavelengths_nm)?)
        } else {
            None
        };
        for (s, &side) in sides.iter().enumerate() {
            for (k, &inc) in incidence_deg.iter().enumerate() {
                let d0 = beam(side, inc);
                let keys = |w: u64| [side as u64, inc.to_bits(), w, 0];
                // The density of exits: walks without absorption.
                let (geo_counts, per_wavelength): (Vec<u64>, Vec<PatchSums>) = match &geometry_a {
                    Some((geometry, a)) => {
                        let (counts, sums) =
                            table_task(control, rays, keys(u64::MAX), seed, &patches, |n, rng| {
                                table_block(geometry, side, d0, n, rng, Some(a), &patches)
                            })?;
                        (counts, vec![(Vec::new(), sums)])
                    }
                    None => {
                        let mid = &stacks[nw / 2];
                        let geometry = mid.with_absorption(|_, _| 0.0)?;
                        let (g, _) =
                            table_task(control, rays, keys(u64::MAX), seed, &patches, |n, rng| {
                                table_block(&geometry, side, d0, n, rng, None, &patches)
                            })?;
                        let mut per = Vec::with_capacity(nw);
                        for (w, stack) in stacks.iter().enumerate() {
                            let (counts, _) = table_task(
                                control,
                                rays,
                                keys(wavelengths_nm[w].to_bits()),
                                seed,
                                &patches,
                                |n, rng| table_block(stack, side, d0, n, rng, None, &patches),
                            )?;
                            per.push((counts, Vec::new()));
                        }
                        (g, per)
                    }
                };
                t.fill(s, k, &geo_counts, &per_wavelength, white);
            }
        }
        t.normalise(leaf, control)?;
        Ok(t)
    }

    /// Fill side `s`, incidence `k` from counts (and weight sums) of its walks:
    /// BDFs per patch, symmetrised about the plane of incidence.
    fn fill(&mut self, s: usize, k: usize, geo: &[u64], per: &[(Vec<u64>, Vec<f64>)], white: bool) {
        let p = self.patches;
        let (nw, ni, np) = (self.wavelengths_nm.len(), self.incidence_deg.len(), p.len());
        let rays = self.rays as f64;
        let mirror = |idx: usize| {
            let (i, j) = (idx / p.phi, idx % p.phi);
            i * p.phi + (p.phi - j) % p.phi
        };
        let exited: u64 = geo.iter().sum();
        for h in 0..2 {
            let pdf = if h == 0 {
                &mut self.pdf_reflect
            } else {
                &mut self.pdf_transmit
            };
            for idx in 0..np {
                let c = 0.5 * (geo[h * np + idx] + geo[h * np + mirror(idx)]) as f64;
                let omega = solid_angle_sr(&p, idx / p.phi);
                pdf[(s * ni + k) * np + idx] = c / (exited.max(1) as f64 * omega);
            }
            let bdf = if h == 0 {
                &mut self.brdf
            } else {
                &mut self.btdf
            };
            for idx in 0..np {
                let omega = p.projected_solid_angle_sr(idx / p.phi);
                let (a, b) = (h * np + idx, h * np + mirror(idx));
                for w in 0..nw {
                    let v = if white {
                        let sums = &per[0].1;
                        0.5 * (sums[a * nw + w] + sums[b * nw + w])
                    } else {
                        let counts = &per[w].0;
                        0.5 * (counts[a] + counts[b]) as f64
                    };
                    bdf[((s * ni + k) * np + idx) * nw + w] = v / (rays * omega);
                }
            }
        }
    }

    /// Scale each (side, incidence, wavelength) so that the interpolated BRDF and BTDF
    /// integrate to the exact solver's reflectance and transmittance for a collimated
    /// beam.
    fn normalise(&mut self, leaf: &Leaf, control: &Control) -> Result<()> {
        let p = self.patches;
        let weights = integration_weights_sr(&p);
        let (nw, ni, np) = (self.wavelengths_nm.len(), self.incidence_deg.len(), p.len());
        for (k, &inc) in self.incidence_deg.clone().iter().enumerate() {
            let instrument = Spectrophotometer::new(Source::Collimated, inc)?;
            let request = Request::new(
                vec![Side::Adaxial, Side::Abaxial],
                self.wavelengths_nm.clone(),
                1,
                self.seed,
            )
            .with_estimator(Estimator::Exact);
            let spectrum = instrument.measure(leaf, &request, control)?;
            for (s, side) in spectrum.sides.iter().enumerate() {
                for w in 0..nw {
                    let targets = [side.reflectance[w], side.transmittance[w]];
                    for (h, &target) in targets.iter().enumerate() {
                        let bdf = if h == 0 {
                            &mut self.brdf
                        } else {
                            &mut self.btdf
                        };
                        let at = |idx: usize| ((s * ni + k) * np + idx) * nw + w;
                        let total: f64 =
                            (0..np).map(|idx| bdf[at(idx)] * weights[idx / p.phi]).sum();
                        if total > 0.0 {
                            let scale = target.max(0.0) / total;
                            (0..np).for_each(|idx| bdf[at(idx)] *= scale);
                        }
                        let out = if h == 0 {
                            &mut self.reflectance
                        } else {
                            &mut self.transmittance
                        };
                        out[(s * ni + k) * nw + w] =
                            if total > 0.0 { target.max(0.0) } else { 0.0 };
                    }
                }
            }
        }
        Ok(())
    }

    /// Check the shapes and values of a table assembled by hand (from a file).
    pub fn validate(&self) -> Result<()> {
        check_increasing("wavelengths_nm", &self.wavelengths_nm)?;
        check_increasing("incidence_deg", &self.incidence_deg)?;
        for &a in &self.incidence_deg {
            check_range("incidence_deg", a, 0.0, true, 90.0, false)?;
        }
        Patches::new(self.patches.theta, self.patches.phi)?;
        let (nw, ni, np) = (
            self.wavelengths_nm.len(),
            self.incidence_deg.len(),
            self.patches.len(),
        );
        let shapes = [
            ("brdf", self.brdf.len(), 2 * ni * np * nw),
            ("btdf", self.btdf.len(), 2 * ni * np * nw),
            ("pdf_reflect", self.pdf_reflect.len(), 2 * ni * np),
            ("pdf_transmit", self.pdf_transmit.len(), 2 * ni * np),
            ("reflectance", self.reflectance.len(), 2 * ni * nw),
            ("transmittance", self.transmittance.len(), 2 * ni * nw),
        ];
        for (name, got, want) in shapes {
            if got != want {
                return Err(Error::invalid(
                    name,
                    format!("{got} values"),
                    &format!("{want} (2 sides x {ni} incidences x {np} patches x {nw} wavelengths as applicable)"),
                ));
            }
        }
        for (name, v) in [
            ("brdf", &self.brdf),
            ("btdf", &self.btdf),
            ("pdf_reflect", &self.pdf_reflect),
            ("pdf_transmit", &self.pdf_transmit),
        ] {
            if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
                return Err(Error::invalid(name, x, "finite values >= 0"));
            }
        }
        Ok(())
    }
}
