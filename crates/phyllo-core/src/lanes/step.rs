//! The lanes' step: every lane's ray advanced by one interface visit with the same
//! arithmetic and no branches (Fresnel, Snell, the lobe draw, the absorbing crossing
//! or its slant path), finished lanes refilled from the feed; the kernel that each
//! instruction set's variant in the module above inlines.

use super::*;

/// The rays in flight.
struct State {
    dx: [f32; LANES],
    dy: [f32; LANES],
    dz: [f32; LANES],
    /// Interface index and direction of travel (1 = down).
    k: [u32; LANES],
    down: [u32; LANES],
    /// ABM-U's split depth.
    p: [f32; LANES],
    /// Analog: the optical depth still to cross before absorption. Path reuse: the
    /// slant path `L` so far, cm.
    tau: [f32; LANES],
    /// Path reuse: the roulette factor and the smallest coefficient (1/cm).
    factor: [f32; LANES],
    a_min: [f32; LANES],
    /// The stack of the ray (an index into [`Tables`]).
    stack: [u32; LANES],
    events: [u32; LANES],
}

impl State {
    /// Put a new ray into lane `i`.
    #[inline(always)]
    fn start(&mut self, i: usize, s: &Start, last: u32) {
        self.dx[i] = s.d.x;
        self.dy[i] = s.d.y;
        self.dz[i] = s.d.z;
        self.k[i] = if s.down { 0 } else { last };
        self.down[i] = u32::from(s.down);
        self.p[i] = s.p;
        self.tau[i] = s.budget;
        self.factor[i] = 1.0;
        self.a_min[i] = s.a_min;
        self.stack[i] = s.stack;
        self.events[i] = 0;
    }
}

/// The instruction-set-independent kernel (inlined into each instruction set's variant
/// in the module above, `walk_avx2`, `walk_avx512` and the portable build): the rays
/// of `feed` through `stacks` ([`Tables`]; the tables are an argument of their own, so
/// that the compiler knows no lane's store changes them, and vectorises the loads).
#[inline(always)]
pub(super) fn walk<
    const FUSED: bool,
    const PERMUTE: bool,
    const WHITE: bool,
    const MULTI: bool,
    Q: Feed,
>(
    stacks: &[StackTable],
    last: u32,
    split: bool,
    lanes: &mut LaneRng,
    feed: &mut Q,
) {
    let one: &StackTable = &stacks[0];
    // The rows of the faces the lanes arrive at, fetched at the start of each step.
    let mut row = [[0.0f32; LANES]; 7];
    let mut s = State {
        dx: [0.0; LANES],
        dy: [0.0; LANES],
        dz: [1.0; LANES],
        k: [0; LANES],
        down: [0; LANES],
        p: [0.0; LANES],
        tau: [0.0; LANES],
        factor: [1.0; LANES],
        a_min: [0.0; LANES],
        stack: [0; LANES],
        events: [0; LANES],
    };
    // Lanes holding a ray (bit i, and 1 in `alive`).
    let mut live: u64 = 0;
    let mut alive = [0u32; LANES];
    for i in 0..LANES {
        match feed.start(lanes, i) {
            Some(r) => {
                s.start(i, &r, last);
                live |= 1 << i;
                alive[i] = 1;
            }
            None => break,
        }
    }
    // The ideal direction and lobe of a lane whose perturbation is still to be drawn
    // (`pending`): a draw that travels the wrong way is redrawn at the next step, while
    // the other lanes go on, so no step repeats for one lane's rejection.
    let mut wx = [0.0f32; LANES];
    let mut wy = [0.0f32; LANES];
    let mut wz = [0.0f32; LANES];
    let mut kexp = [1.0f32; LANES];
    let mut pending = [0u32; LANES];
    let mut done = [0u32; LANES];
    while live != 0 {
        // Every lane's row, before the step: the loop below then has no gathers
        // (which would make the vectoriser choose half the width). With one stack and
        // AVX2, eight lanes at a time by permutes of the table's columns; otherwise
        // lane by lane. Without a split layer the splits stay 0.
        #[cfg(target_arch = "x86_64")]
        if PERMUTE && !MULTI {
            let columns = if split { 7 } else { 5 };
            // SAFETY: PERMUTE is set only by the AVX2 and AVX-512 builds.
            unsafe { fetch_avx2(one, columns, &s.k, &s.down, &mut row) };
        }
        if !(cfg!(target_arch = "x86_64") && PERMUTE && !MULTI) {
            macro_rules! fetch {
                ($columns:expr) => {
                    for i in 0..LANES {
                        let f = ((2 * s.k[i] + s.down[i]) % FACES as u32) as usize;
                        let r = if MULTI {
                            &stacks[s.stack[i] as usize].rows[f]
                        } else {
                            &one.rows[f]
                        };
                        for j in 0..$columns {
                            row[j][i] = r[j];
                        }
                    }
                };
            }
            if split {
                fetch!(7);
            } else {
                fetch!(5);
            }
        }
        // One interface visit of every lane, in one loop: a lane's state stays in
        // registers through the step, and the build interleaves the loop's vector
        // iterations (`.cargo/config.toml`), so that groups of lanes hide each other's
        // latencies.
        for i in 0..LANES {
            let mut w = [lanes.s[0][i], lanes.s[1][i], lanes.s[2][i], lanes.s[3][i]];
            let u_fresnel = next_uniform(&mut w);
            let u_polar = next_uniform(&mut w);
            let u_azimuth = next_uniform(&mut w);
            let u_roulette = if WHITE { next_uniform(&mut w) } else { 0.0 };
            for j in 0..4 {
                lanes.s[j][i] = w[j];
            }
            let alive = alive[i] != 0;
            let (mut x, mut y, mut z) = (s.dx[i], s.dy[i], s.dz[i]);
            let k = s.k[i];
            let mut down = s.down[i] != 0;
            let waiting = pending[i] != 0;

            // Fresnel, reflect or refract (spec 1.1 step 2; eqs. 2-4), unless the lane
            // is still drawing its last perturbation.
            let eta = row[0][i];
            let mu = z.abs();
            let sin2_t = snell::sin2_t(eta, mu);
            let cos_t = snell::cos_t(sin2_t);
            let reflectance = fresnel::reflectance(eta, mu, sin2_t, cos_t);
            let refl = u_fresnel <= reflectance;
            let moved = if refl {
                snell::reflect(Vec3::new(x, y, z))
            } else {
                snell::refract(Vec3::new(x, y, z), eta, cos_t)
            };
            let (nx, ny, nz) = (moved.x, moved.y, moved.z);
            // The lobe of the outcome and, below, its layer, each picked as
            // `r a + (1 - r) b` with r = 0 or 1 (exact for finite numbers; only the sign
            // of a zero can change, which a crossing of nothing ignores): a select of
            // two loads would become a load from a selected address, a gather.
            let pick = |r: bool, a: f32, b: f32| {
                let r = if r { 1.0f32 } else { 0.0 };
                a * r + b * (1.0 - r)
            };
            let kl = pick(refl, row[1][i], row[2][i]);
            let ix = if waiting { wx[i] } else { nx };
            let iy = if waiting { wy[i] } else { ny };
            let iz = if waiting { wz[i] } else { nz };
            let ke = if waiting { kexp[i] } else { kl };
            down ^= refl && !waiting;
            x = ix;
            y = iy;
            z = iz;
            let perturb = alive && (waiting || kl > 0.0);

            // The lobe around the ideal direction (spec 1.1 step 3; eqs. 5-6); a draw
            // that travels the wrong way stays pending for the next step.
            let cos_a = lobe::cos_alpha::<f32, FUSED>(ke, u_polar);
            let d = lobe::around::<f32, FUSED>(Vec3::new(ix, iy, iz), cos_a, u_azimuth);
            let ok = lobe::travels(d, down);
            let take = perturb && ok;
            x = if take { d.x } else { x };
            y = if take { d.y } else { y };
            z = if take { d.z } else { z };
            let still = perturb && !ok;

            // Leave, or cross the next layer (spec 1.1 step 1; eqs. 7-8), once the
            // direction is settled.
            let bottom = down && k == last;
            let top = !down && k == 0;
            let moving = !(bottom || top || still);
            let k_next = if !moving {
                k
            } else if down {
                k + 1
            } else {
                k - 1
            };
            let outcome = refl && !waiting;
            let xl = pick(outcome, row[3][i], row[4][i]);
            let s1 = pick(outcome, row[5][i], row[6][i]);
            let sieve = xl.is_sign_negative();
            let cross = moving && xl != 0.0;
            let depth = beer::crossing::<f32, FUSED>(xl.abs(), s1, s.p[i], z.abs(), sieve);
            let mut tau = s.tau[i];
            let mut factor = s.factor[i];
            let ended_inside = if WHITE {
                // The slant path grows; roulette on the largest weight (PathRecorder).
                tau = if cross { tau + depth } else { tau };
                let w_max = factor * beer::attenuation_with::<f32, FUSED>(s.a_min[i], tau);
                let play = cross && w_max < ROULETTE_THRESHOLD as f32;
                let keep = w_max * (1.0 / ROULETTE_THRESHOLD as f32);
                let survive = u_roulette < keep;
                factor = if play && survive {
                    factor / keep
                } else {
                    factor
                };
                play && !survive
            } else {
                // The crossing spends a t / mu of the ray's budget.
                tau = if cross { tau - depth } else { tau };
                tau < 0.0
            };
            let events = s.events[i] + u32::from(!waiting);
            let stuck = events >= MAX_EVENTS;
            // 1 = top, 2 = bottom, 3 = absorbed, 0 = going on.
            done[i] = if still {
                0
            } else if top {
                1
            } else if bottom {
                2
            } else if ended_inside || stuck {
                3
            } else {
                0
            };
            s.tau[i] = tau;
            s.factor[i] = factor;
            s.dx[i] = x;
            s.dy[i] = y;
            s.dz[i] = z;
            s.k[i] = k_next;
            s.down[i] = u32::from(down);
            s.events[i] = events;
            wx[i] = ix;
            wy[i] = iy;
            wz[i] = iz;
            kexp[i] = ke;
            pending[i] = u32::from(still);
        }
        // Report the ended rays and refill their lanes.
        let mut ended = 0u64;
        for (i, &d) in done.iter().enumerate() {
            ended |= u64::from(d != 0) << i;
        }
        ended &= live;
        while ended != 0 {
            let i = ended.trailing_zeros() as usize;
            ended &= ended - 1;
            let exit = match done[i] {
                1 => Exit::Top,
                2 => Exit::Bottom,
                _ => Exit::Absorbed,
            };
            feed.end(
                i,
                &End {
                    exit,
                    direction: Vec3::new(s.dx[i], s.dy[i], s.dz[i]).to_unit_f64(),
                    events: s.events[i],
                    path_cm: if WHITE { f64::from(s.tau[i]) } else { 0.0 },
                    factor: f64::from(s.factor[i]),
                },
            );
            match feed.start(lanes, i) {
                Some(r) => s.start(i, &r, last),
                None => {
                    live &= !(1 << i);
                    alive[i] = 0;
                }
            }
        }
    }
}

/// The first `columns` numbers of every lane's row from `table`, eight lanes at a time:
/// each column's 32 faces in four registers, looked up by the lanes' faces
/// `2 k + down` with permutes and blends on the face's bits 3 and 4.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn fetch_avx2(
    table: &StackTable,
    columns: usize,
    k: &[u32; LANES],
    down: &[u32; LANES],
    row: &mut [[f32; LANES]; 7],
) {
    use std::arch::x86_64::*;
    for g in (0..LANES).step_by(8) {
        // SAFETY (all loads and stores): 8 numbers from g < LANES - 7 in arrays of
        // LANES, and from 0, 8, 16, 24 in arrays of FACES = 32.
        let kv = _mm256_loadu_si256(k[g..].as_ptr().cast());
        let dv = _mm256_loadu_si256(down[g..].as_ptr().cast());
        let face = _mm256_and_si256(
            _mm256_add_epi32(_mm256_slli_epi32(kv, 1), dv),
            _mm256_set1_epi32(FACES as i32 - 1),
        );
        // Bits 3 and 4 of the face in the sign bits that blends read.
        let bit3 = _mm256_castsi256_ps(_mm256_slli_epi32(face, 28));
        let bit4 = _mm256_castsi256_ps(_mm256_slli_epi32(face, 27));
        for (j, col) in table.cols.iter().enumerate().take(columns) {
            let t =
                |q: usize| _mm256_permutevar8x32_ps(_mm256_loadu_ps(col[8 * q..].as_ptr()), face);
            let lo = _mm256_blendv_ps(t(0), t(1), bit3);
            let hi = _mm256_blendv_ps(t(2), t(3), bit3);
            _mm256_storeu_ps(row[j][g..].as_mut_ptr(), _mm256_blendv_ps(lo, hi, bit4));
        }
    }
}
