//! Where the light comes from: the side of the leaf it falls on, and the emitter that
//! sends it (spec 3.1, paper eqs. 14-16).
//!
//! Emitter: a disk of radius 8 mm whose centre lies 30 mm from the specimen centre in
//! the direction of incidence, facing the specimen; origins uniform on it (eq. 14).
//! Specimen: a square of 40 mm^2 split into two triangles, targets uniform on it
//! (eqs. 15-16). A ray's direction is `normalize(target - origin)`. A collimated beam
//! sends every ray along the nominal direction instead.
//!
//! Directions are drawn in the frame of the illuminated side (its normal up, `+z`; the
//! light travels toward `-x` for azimuth 0), then put into the leaf's frame by
//! [`Side::orient`]: unchanged for the adaxial side, the leaf turned over about its x
//! axis for the abaxial side.

use crate::error::{check_range, Error, Result};
use crate::fastmath::sincos_2pi;
use crate::rng::{uniform, WalkRng};
use crate::vec3::Vec3;
use serde::{Deserialize, Serialize};

/// The side of the leaf that faces the light.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The face (upper side, interface 1 first).
    Adaxial,
    /// The back (lower side, interface K first).
    Abaxial,
}

impl Side {
    /// `"adaxial"` or `"abaxial"`.
    pub fn name(self) -> &'static str {
        match self {
            Side::Adaxial => "adaxial",
            Side::Abaxial => "abaxial",
        }
    }

    /// A direction in the frame of this side (its normal up) in the leaf's frame, and
    /// back: the identity for the adaxial side; for the abaxial side the leaf turned
    /// over about its x axis, `(x, y, z) -> (x, -y, -z)` (a rotation, so azimuths keep
    /// their sense seen from the illuminated side). An involution.
    #[inline(always)]
    pub fn orient(self, d: Vec3) -> Vec3 {
        match self {
            Side::Adaxial => d,
            Side::Abaxial => Vec3::new(d.x, -d.y, -d.z),
        }
    }

    /// The sides named by `adaxial`, `abaxial` or `both`.
    pub fn parse_many(text: &str) -> Result<Vec<Side>> {
        match text {
            "adaxial" => Ok(vec![Side::Adaxial]),
            "abaxial" => Ok(vec![Side::Abaxial]),
            "both" => Ok(vec![Side::Adaxial, Side::Abaxial]),
            other => Err(Error::invalid(
                "side",
                format!("{other:?}"),
                "adaxial, abaxial or both",
            )),
        }
    }
}

/// Emitter disk radius, mm (spec 3.1).
pub const DISK_RADIUS_MM: f64 = 8.0;
/// Distance from the specimen centre to the emitter centre, mm.
pub const DISK_DISTANCE_MM: f64 = 30.0;
/// Specimen area, mm^2.
pub const SPECIMEN_AREA_MM2: f64 = 40.0;

/// The kind of light source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// The paper's disk emitter and two-triangle specimen.
    Disk,
    /// A collimated beam along the nominal direction.
    Collimated,
}

impl Source {
    /// `"disk"` or `"collimated"`.
    pub fn name(self) -> &'static str {
        match self {
            Source::Disk => "disk",
            Source::Collimated => "collimated",
        }
    }
}

impl std::str::FromStr for Source {
    type Err = Error;
    fn from_str(s: &str) -> Result<Source> {
        match s {
            "disk" => Ok(Source::Disk),
            "collimated" => Ok(Source::Collimated),
            other => Err(Error::invalid(
                "source",
                format!("{other:?}"),
                "disk or collimated",
            )),
        }
    }
}

/// The disk's frame in the illuminated side's frame: its centre and two unit vectors
/// spanning it, and the nominal direction of the light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Centre of the disk, mm.
    pub centre: Vec3,
    /// Unit vectors spanning the disk (in the plane of incidence, and along y).
    pub u1: Vec3,
    /// See `u1`.
    pub u2: Vec3,
    /// The nominal direction of the light.
    pub nominal: Vec3,
}

impl Frame {
    /// The frame of a source at `incidence_deg` from the normal, at `+x`: light travels
    /// toward `-x` and down.
    pub fn at(incidence_deg: f64) -> Frame {
        let (s, c) = incidence_deg.to_radians().sin_cos();
        Frame {
            centre: Vec3::new(s, 0.0, c) * DISK_DISTANCE_MM,
            u1: Vec3::new(c, 0.0, -s),
            u2: Vec3::new(0.0, 1.0, 0.0),
            nominal: Vec3::new(-s, 0.0, -c),
        }
    }
}

/// A light source set to an angle of incidence and an azimuth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Emitter {
    /// Disk emitter or collimated beam.
    pub source: Source,
    /// Nominal angle of incidence from the normal, degrees, in `[0, 90)`.
    pub incidence_deg: f64,
    frame: Frame,
    /// `(sin, cos)` of the azimuth the source is turned to about the normal.
    rotation: (f64, f64),
}

impl Emitter {
    /// A source at `incidence_deg` in `[0, 90)` from the normal, turned by
    /// `azimuth_deg` (any finite number) about it.
    pub fn new(source: Source, incidence_deg: f64, azimuth_deg: f64) -> Result<Emitter> {
        check_range("incidence_deg", incidence_deg, 0.0, true, 90.0, false)?;
        check_range(
            "azimuth_deg",
            azimuth_deg,
            f64::NEG_INFINITY,
            false,
            f64::INFINITY,
            false,
        )?;
        Ok(Emitter {
            source,
            incidence_deg,
            frame: Frame::at(incidence_deg),
            rotation: azimuth_deg.to_radians().sin_cos(),
        })
    }

    /// The disk's frame at azimuth 0.
    pub fn frame(&self) -> &Frame {
        &self.frame
    }

    /// The nominal direction of the light onto the illuminated side (going down).
    pub fn nominal_direction(&self) -> Vec3 {
        self.turn(self.frame.nominal)
    }

    /// `d` turned by the source's azimuth about the normal.
    #[inline(always)]
    fn turn(&self, d: Vec3) -> Vec3 {
        let (s, c) = self.rotation;
        Vec3::new(c * d.x - s * d.y, s * d.x + c * d.y, d.z)
    }

    /// One incident direction onto the illuminated side from five uniforms, and
    /// whether it counts: the disk's rays from below the specimen plane (only beyond
    /// about 75 degrees, where part of the disk lies below it) do not, and are drawn
    /// again. Without branches, so that the walk's lanes draw many at once.
    #[inline(always)]
    pub fn drawn(&self, u: [f64; 5]) -> (Vec3, bool) {
        match self.source {
            Source::Collimated => (self.nominal_direction(), true),
            Source::Disk => {
                let (d, ok) = self.disk_direction(u);
                (self.turn(d), ok)
            }
        }
    }

    /// The disk emitter's direction from five uniforms (eqs. 14-16) and whether it
    /// arrives from above.
    #[inline(always)]
    fn disk_direction(&self, u: [f64; 5]) -> (Vec3, bool) {
        let f = &self.frame;
        // eq. 14: origin uniform on the disk.
        let r = DISK_RADIUS_MM * u[1].sqrt();
        let (sp, cp) = sincos_2pi(u[0]);
        let origin = f.centre + f.u1 * (r * cp) + f.u2 * (r * sp);
        // eqs. 15-16: target uniform on one of two equal triangles, (q0, q1, q2) =
        // ((-h, -h), (h, -h), (h, h)) or ((-h, -h), (h, h), (-h, h)).
        let h = 0.5 * SPECIMEN_AREA_MM2.sqrt();
        let first = u[2] < 0.5;
        let (q1x, q1y) = if first { (h, -h) } else { (h, h) };
        let (q2x, q2y) = if first { (h, h) } else { (-h, h) };
        let s = 1.0 - (1.0 - u[3]).sqrt();
        let t = (1.0 - s) * u[4];
        let target = Vec3::new(
            -h + s * (q1x + h) + t * (q2x + h),
            -h + s * (q1y + h) + t * (q2y + h),
            0.0,
        );
        let d = (target - origin).normalized();
        (d, d.z < 0.0)
    }

    /// [`Self::drawn`] as an option (`None`: draw again).
    #[inline(always)]
    pub fn direction(&self, u: [f64; 5]) -> Option<Vec3> {
        let (d, ok) = self.drawn(u);
        ok.then_some(d)
    }

    /// The source as the walks draw from it, for rays into the leaf on `side`.
    pub fn rays_into(&self, side: Side) -> Incident<'_> {
        Incident {
            emitter: self,
            side,
        }
    }

    /// Draw an incident direction into the leaf on `side` from `rng`, five uniforms per
    /// try for either source.
    #[inline]
    pub fn sample(&self, side: Side, rng: &mut WalkRng) -> Vec3 {
        draw(&|u| self.direction(u).map(|d| side.orient(d)), rng)
    }
}

/// Where rays come from, as the walks draw them: the direction of one ray into the
/// leaf from five uniforms and whether to keep it (`false`: draw again). Any
/// `Fn([f64; 5]) -> Option<Vec3>` is one.
pub trait RaySource {
    /// The direction of one ray from five uniforms in `[0, 1)`, and whether it counts
    /// (without branches where it can, so that the lanes draw many at once).
    fn direction(&self, u: [f64; 5]) -> (Vec3, bool);

    /// `Some(d)` when every ray has direction `d` (then no uniforms are drawn).
    fn fixed(&self) -> Option<Vec3> {
        None
    }
}

impl<F: Fn([f64; 5]) -> Option<Vec3>> RaySource for F {
    #[inline(always)]
    fn direction(&self, u: [f64; 5]) -> (Vec3, bool) {
        let d = self(u);
        (d.unwrap_or_default(), d.is_some())
    }
}

/// A direction from `source`, drawing five uniforms from `rng` until it gives one.
#[inline]
pub fn draw<S: RaySource>(source: &S, rng: &mut WalkRng) -> Vec3 {
    if let Some(d) = source.fixed() {
        return d;
    }
    loop {
        let u = [
            uniform(rng),
            uniform(rng),
            uniform(rng),
            uniform(rng),
            uniform(rng),
        ];
        if let (d, true) = source.direction(u) {
            return d;
        }
    }
}

/// The rays of an [`Emitter`] into the leaf on one side.
#[derive(Debug, Clone, Copy)]
pub struct Incident<'a> {
    emitter: &'a Emitter,
    side: Side,
}

impl RaySource for Incident<'_> {
    #[inline(always)]
    fn direction(&self, u: [f64; 5]) -> (Vec3, bool) {
        let (d, ok) = self.emitter.drawn(u);
        (self.side.orient(d), ok)
    }

    #[inline(always)]
    fn fixed(&self) -> Option<Vec3> {
        match self.emitter.source {
            Source::Collimated => Some(self.side.orient(self.emitter.nominal_direction())),
            Source::Disk => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::stream;

    #[test]
    fn incidence_outside_zero_to_ninety_is_an_error() {
        assert!(Emitter::new(Source::Disk, 90.0, 0.0).is_err());
        assert!(Emitter::new(Source::Disk, -1.0, 0.0).is_err());
        assert!(Emitter::new(Source::Disk, 10.0, f64::NAN).is_err());
        assert!(Emitter::new(Source::Disk, 89.0, 0.0).is_ok());
    }

    #[test]
    fn disk_directions_spread_about_fifteen_degrees_around_the_nominal() {
        let e = Emitter::new(Source::Disk, 8.0, 0.0).unwrap();
        let mut rng = stream(3, &[]);
        let nominal = e.nominal_direction();
        let mut max_angle: f64 = 0.0;
        let mut mean = Vec3::default();
        let n = 100_000;
        for _ in 0..n {
            let d = e.sample(Side::Adaxial, &mut rng);
            assert!(d.z < 0.0);
            max_angle = max_angle.max(d.dot(nominal).min(1.0).acos().to_degrees());
            mean = mean + d;
        }
        // atan(8/30) = 14.9 degrees, plus up to atan(4.47/30) from the specimen.
        assert!(max_angle > 12.0 && max_angle < 25.0, "{max_angle}");
        let m = (mean * (1.0 / n as f64)).normalized();
        assert!(m.dot(nominal).acos().to_degrees() < 0.5);
    }

    #[test]
    fn grazing_disk_only_sends_rays_from_above() {
        let e = Emitter::new(Source::Disk, 89.0, 0.0).unwrap();
        let mut rng = stream(4, &[]);
        for _ in 0..10_000 {
            assert!(e.sample(Side::Adaxial, &mut rng).z < 0.0);
            assert!(e.sample(Side::Abaxial, &mut rng).z > 0.0);
        }
    }

    #[test]
    fn the_source_comes_from_its_azimuth_and_the_abaxial_side_is_turned_over() {
        let e = Emitter::new(Source::Collimated, 30.0, 90.0).unwrap();
        let mut rng = stream(1, &[]);
        let d = e.sample(Side::Adaxial, &mut rng);
        // Light from +y travels toward -y and down.
        assert!(
            d.x.abs() < 1e-12 && (d.y + 0.5).abs() < 1e-12 && d.z < 0.0,
            "{d:?}"
        );
        let d = e.sample(Side::Abaxial, &mut rng);
        assert!((d.y - 0.5).abs() < 1e-12 && d.z > 0.0, "{d:?}");
        let v = Vec3::new(0.1, 0.2, 0.3);
        assert_eq!(Side::Abaxial.orient(Side::Abaxial.orient(v)), v);
    }
}
