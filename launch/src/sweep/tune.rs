//! The search of the tuned schedule (placeholder while the search is written).

/// Arguments of `launch sweep tune`.
#[derive(clap::Args, Debug)]
pub struct TuneArgs {}

/// Runs `launch sweep tune`.
///
/// # Errors
/// None yet.
pub fn main(_a: &TuneArgs) -> anyhow::Result<()> {
    Ok(())
}
