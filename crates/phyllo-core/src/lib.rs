//! phyllo-core: the algorithmic BDF model of plant leaves (Baranoski & Rokne 1997) and
//! its descendants, as one random walk over a data-driven stack of interfaces, with
//! estimators and virtual instruments kept apart from it.
//!
//! Data flow: leaf parameters -> model ([`models`]) -> [`stack::Stack`] -> [`walk`] ->
//! [`estimator`] -> instrument ([`spectrophotometer`]) -> numbers with standard errors.
//! The physics is defined in `docs/spec.rst`; equation numbers in the doc
//! comments refer to it or to the paper.

pub mod beer;
pub mod bsdf;
pub mod control;
pub mod data;
pub mod error;
pub mod estimator;
pub mod exact;
pub mod fastmath;
pub mod fresnel;
pub mod goniophotometer;
pub mod interactions;
pub mod lanes;
pub mod lobe;
pub mod measured;
pub mod measurement;
pub mod models;
pub mod options;
pub mod patches;
pub mod pathset;
pub mod presets;
pub mod real;
pub mod records;
pub mod rng;
pub mod schedule;
pub mod snell;
pub mod source;
pub mod spectrophotometer;
pub mod stack;
pub mod vec3;
pub mod walk;

pub use bsdf::{BsdfTable, LeafBsdf};
pub use control::Control;
pub use error::{Error, Result};
pub use goniophotometer::{Bdf, Goniophotometer, Patches};
pub use measurement::{Estimator, Request, SideSpectrum, Spectrum};
pub use models::Leaf;
pub use options::{MeasureOptions, Measurement, Provenance};
pub use source::Side;
pub use source::Source;
pub use spectrophotometer::Spectrophotometer;
