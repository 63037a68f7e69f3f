//! Every integration test of the phyllo command, one module per file, in one test binary: one
//! compile and link of the crate under test instead of one per file.

mod common;

mod abm_cli;
mod cli;
mod gonio;
mod hardening;
