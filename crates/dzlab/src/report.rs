//! `dzlab reproduce STUDY`.
use anyhow::{Result, bail};
use std::path::Path;
use std::process::ExitCode;

/// Runs a built-in study.
pub fn reproduce(study: &str, _out: &Path, _scenarios: &Path) -> Result<ExitCode> {
    bail!("unknown study `{study}`")
}
