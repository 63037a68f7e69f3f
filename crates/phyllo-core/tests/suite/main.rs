//! Every integration test of phyllo-core, one module per file, in one test binary: one
//! compile and link of the crate under test instead of one per file.

mod common;

mod abm_models;
mod bsdf;
mod dorsiventral;
mod estimators;
mod exact;
mod exact_imports;
mod fuzz_parsers;
mod goniophotometer;
mod independent_walker;
mod lanes;
mod layers;
mod physics;
mod properties;
mod reference_outputs;
