//! The goals check (placeholder while the search is written).

/// Arguments of `launch sweep goals`.
#[derive(clap::Args, Debug)]
pub struct GoalsArgs {}

/// Runs `launch sweep goals`.
///
/// # Errors
/// None yet.
pub fn main(_a: &GoalsArgs) -> anyhow::Result<()> {
    Ok(())
}
