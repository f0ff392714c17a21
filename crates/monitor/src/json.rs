//! What JSON cannot say as it is (private).

use serde::{Deserialize, Deserializer};

/// Reads a float that may be NaN: JSON has no NaN, `serde_json` writes a non-finite
/// float as `null`, and this reads `null` back as NaN (an infinity comes back as NaN
/// too: both mean "no finite value" wherever the summary allows them).
pub(crate) fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}
