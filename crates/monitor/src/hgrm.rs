//! `.hgrm` text: a histogram's percentile distribution, byte for byte as HdrHistogram's
//! Java `AbstractHistogram.outputPercentileDistribution(printStream, ticks, ratio)`
//! prints it, so that HdrHistogram's plotter (and anything else that reads `.hgrm`)
//! reads ours.
//!
//! The layout (Java's format strings, `p` = the histogram's significant digits):
//!
//! ```text
//! %12s %14s %10s %14s\n\n          Value, Percentile, TotalCount, 1/(1-Percentile)
//! %12.{p}f %2.12f %10d %14.2f\n    one row per percentile tick
//! %12.{p}f %2.12f %10d\n           the last row, at percentile 1.0
//! #[Mean    = %12.{p}f, StdDeviation   = %12.{p}f]\n
//! #[Max     = %12.{p}f, Total count    = %12d]\n
//! #[Buckets = %12d, SubBuckets     = %12d]\n
//! ```
//!
//! Three details of Java that this module reproduces, because they show in the text:
//! - the percentile ticks: starting at 0 %, each step is `100 / (ticks · 2^(⌊log2(100 /
//!   (100 − level))⌋ + 1))` percent, integer truncations included, and a row is printed
//!   at the first recorded value whose cumulative percentile reaches the tick; the
//!   `Percentile` column is the tick, not the value's exact percentile;
//! - the values printed are the highest value equivalent to each recorded value (its
//!   bucket's top), mean and standard deviation are computed on bucket medians;
//! - `%f` rounds half up on the shortest decimal representation of the double
//!   (`String.format("%.1f", 0.15)` is `0.2`, where C and Rust print `0.1`): see
//!   [`java_fixed`].
//!
//! The Rust `hdrhistogram` crate has no text output; the Python port (`hdrh`) prints
//! other percentile ticks (it drops Java's truncations) and another footer, so the
//! tests check this module against files made by the Java implementation itself.

use std::io::{self, Write};

use hdrhistogram::Histogram;

/// Writes the percentile distribution of `h` to `w` in the layout of Java's
/// `outputPercentileDistribution(printStream, percentile_ticks_per_half_distance,
/// output_value_unit_scaling_ratio)`: every value is divided by
/// `output_value_unit_scaling_ratio` (1000 turns ns into µs, as the monitor's `.hgrm`
/// files are written). `percentile_ticks_per_half_distance` is the number of rows per
/// halving of the distance to 100 % (Java's default and the customary value: 5); 0 is
/// taken as 1.
///
/// # Errors
/// What `w` returns.
///
/// # Examples
/// ```
/// use hdrhistogram::Histogram;
/// let mut h = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).unwrap();
/// h.record(1500).unwrap();
/// let mut text = Vec::new();
/// monitor::hgrm::write_percentile_distribution(&h, &mut text, 5, 1000.0).unwrap();
/// let text = String::from_utf8(text).unwrap();
/// assert!(text.starts_with("       Value     Percentile TotalCount 1/(1-Percentile)\n\n"));
/// assert!(text.contains("       1.500 1.000000000000          1\n"));
/// ```
pub fn write_percentile_distribution(
    h: &Histogram<u64>,
    w: &mut impl Write,
    percentile_ticks_per_half_distance: u32,
    output_value_unit_scaling_ratio: f64,
) -> io::Result<()> {
    let p = usize::from(h.sigfig());
    let ratio = output_value_unit_scaling_ratio;
    writeln!(
        w,
        "{:>12} {:>14} {:>10} {:>14}\n",
        "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
    )?;
    for row in percentile_rows(h, percentile_ticks_per_half_distance) {
        let value = java_fixed(row.value as f64 / ratio, p);
        let percentile = java_fixed(row.percentile_level / 100.0, 12);
        if row.percentile_level != 100.0 {
            let inverse = java_fixed(1.0 / (1.0 - row.percentile_level / 100.0), 2);
            writeln!(
                w,
                "{value:>12} {percentile:>2} {:>10} {inverse:>14}",
                row.total_count
            )?;
        } else {
            writeln!(w, "{value:>12} {percentile:>2} {:>10}", row.total_count)?;
        }
    }
    let (mean, std_dev) = java_mean_and_std_dev(h);
    writeln!(
        w,
        "#[Mean    = {:>12}, StdDeviation   = {:>12}]",
        java_fixed(mean / ratio, p),
        java_fixed(std_dev / ratio, p)
    )?;
    writeln!(
        w,
        "#[Max     = {:>12}, Total count    = {:>12}]",
        java_fixed(java_max(h) as f64 / ratio, p),
        h.len()
    )?;
    writeln!(
        w,
        "#[Buckets = {:>12}, SubBuckets     = {:>12}]",
        h.buckets(),
        sub_bucket_count(h.sigfig())
    )
}

/// [`write_percentile_distribution`] into a `String`.
pub fn percentile_distribution_string(
    h: &Histogram<u64>,
    percentile_ticks_per_half_distance: u32,
    output_value_unit_scaling_ratio: f64,
) -> String {
    let mut out = Vec::new();
    write_percentile_distribution(
        h,
        &mut out,
        percentile_ticks_per_half_distance,
        output_value_unit_scaling_ratio,
    )
    .expect("writing to a Vec cannot fail");
    String::from_utf8(out).expect("the text is ASCII")
}

/// One row of the percentile distribution, before formatting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PercentileRow {
    /// The highest value equivalent to the recorded value the tick landed on (unscaled).
    pub value: u64,
    /// The percentile tick, 0 to 100 (the last row is exactly 100).
    pub percentile_level: f64,
    /// Values recorded up to and including this value.
    pub total_count: u64,
}

/// The rows Java's `PercentileIterator` yields for `h`: what the `.hgrm` text and the
/// percentile plot show. Empty for an empty histogram.
pub fn percentile_rows(
    h: &Histogram<u64>,
    percentile_ticks_per_half_distance: u32,
) -> Vec<PercentileRow> {
    let ticks = i64::from(percentile_ticks_per_half_distance.max(1));
    let total = h.len();
    let mut rows = Vec::new();
    if total == 0 {
        return rows;
    }
    let mut level = 0.0_f64;
    let mut cumulative = 0_u64;
    for v in h.iter_recorded() {
        cumulative += v.count_at_value();
        let value = v.value_iterated_to();
        // Java reports the same value again for every tick its cumulative count reaches.
        while 100.0 * cumulative as f64 / total as f64 >= level {
            rows.push(PercentileRow {
                value,
                percentile_level: level,
                total_count: cumulative,
            });
            level = next_percentile_level(level, ticks);
            if cumulative >= total {
                // Java's iterator takes "one additional last step to 100 %" once every
                // count is consumed.
                rows.push(PercentileRow {
                    value,
                    percentile_level: 100.0,
                    total_count: cumulative,
                });
                return rows;
            }
        }
    }
    rows
}

/// `PercentileIterator.incrementIterationLevel`, with Java's integer truncations and
/// wrapping arithmetic.
fn next_percentile_level(level: f64, ticks: i64) -> f64 {
    let halvings = ((100.0 / (100.0 - level)).ln() / 2.0_f64.ln()) as i64;
    let half_distance = 2.0_f64.powf(halvings.wrapping_add(1) as f64) as i64;
    let reporting_ticks = ticks.wrapping_mul(half_distance);
    level + 100.0 / reporting_ticks as f64
}

/// Java's `getMean()` and `getStdDeviation()`: bucket medians weighted by their counts,
/// summed in index order and divided once by the total.
fn java_mean_and_std_dev(h: &Histogram<u64>) -> (f64, f64) {
    let total = h.len();
    if total == 0 {
        return (0.0, 0.0);
    }
    let mut sum = 0.0_f64;
    for v in h.iter_recorded() {
        sum += h.median_equivalent(v.value_iterated_to()) as f64 * v.count_at_value() as f64;
    }
    let mean = sum / total as f64;
    let mut deviations = 0.0_f64;
    for v in h.iter_recorded() {
        let d = h.median_equivalent(v.value_iterated_to()) as f64 - mean;
        deviations += d * d * v.count_at_value() as f64;
    }
    (mean, (deviations / total as f64).sqrt())
}

/// Java's `getMaxValue()`: the top of the highest recorded value's bucket, 0 when empty.
fn java_max(h: &Histogram<u64>) -> u64 {
    if h.is_empty() {
        0
    } else {
        h.max()
    }
}

/// Java's `subBucketCount` for `sigfig` significant digits: the power of two just above
/// `2·10^sigfig`.
fn sub_bucket_count(sigfig: u8) -> u64 {
    let largest = 2.0 * 10f64.powi(i32::from(sigfig));
    let magnitude = (largest.ln() / 2.0_f64.ln()).ceil() as u32;
    1 << magnitude.max(1)
}

/// `x` with `precision` digits after the point, as Java's `String.format("%.{precision}f",
/// x)` writes it in `Locale.US`: the shortest decimal that reads back as `x`, rounded
/// half up at the last kept digit (Rust's `{:.prec$}` rounds the exact binary value
/// instead, so `0.15` gives `0.1` there and `0.2` here); `NaN`, `Infinity`, `-Infinity`
/// for the non-finite values.
///
/// # Examples
/// ```
/// use monitor::hgrm::java_fixed;
/// assert_eq!(java_fixed(0.15, 1), "0.2");
/// assert_eq!(java_fixed(1.0005, 3), "1.001");
/// assert_eq!(java_fixed(0.125, 2), "0.13");
/// assert_eq!(java_fixed(9.9996, 3), "10.000");
/// assert_eq!(java_fixed(f64::INFINITY, 2), "Infinity");
/// ```
pub fn java_fixed(x: f64, precision: usize) -> String {
    if x.is_nan() {
        return "NaN".to_string();
    }
    if x.is_infinite() {
        return if x > 0.0 { "Infinity" } else { "-Infinity" }.to_string();
    }
    let negative = x.is_sign_negative();
    // Shortest round-trip digits: `d.ddd…e±x`, i.e. value = 0.d1 d2 … dn × 10^point.
    let sci = format!("{:e}", x.abs());
    let (mantissa, exponent) = sci.split_once('e').expect("{:e} always has an exponent");
    let exponent: i64 = exponent.parse().expect("{:e} writes a decimal exponent");
    let digits: Vec<u8> = mantissa
        .bytes()
        .filter(u8::is_ascii_digit)
        .map(|b| b - b'0')
        .collect();
    let point = exponent + 1;
    // N = x·10^precision rounded half up: its digits are the first `kept` digits.
    let kept = point + precision as i64;
    let mut n: Vec<u8> = if kept > 0 {
        let mut v: Vec<u8> = digits.iter().copied().take(kept as usize).collect();
        v.resize(kept as usize, 0);
        v
    } else {
        Vec::new()
    };
    let round_digit = if kept >= 0 {
        digits.get(kept as usize).copied().unwrap_or(0)
    } else {
        0
    };
    if round_digit >= 5 {
        let mut i = n.len();
        loop {
            if i == 0 {
                n.insert(0, 1);
                break;
            }
            i -= 1;
            if n[i] == 9 {
                n[i] = 0;
            } else {
                n[i] += 1;
                break;
            }
        }
    }
    // At least one integer digit before the point.
    while n.len() < precision + 1 {
        n.insert(0, 0);
    }
    let split = n.len() - precision;
    let first_nonzero = n[..split].iter().position(|&d| d != 0).unwrap_or(split - 1);
    let mut s = String::with_capacity(n.len() + 2);
    if negative {
        s.push('-');
    }
    s.extend(n[first_nonzero..split].iter().map(|d| char::from(b'0' + d)));
    if precision > 0 {
        s.push('.');
        s.extend(n[split..].iter().map(|d| char::from(b'0' + d)));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn java_fixed_rounds_half_up_on_the_shortest_digits() {
        // Every pair was printed by Java 17's String.format(Locale.US, ...).
        let cases: &[(f64, usize, &str)] = &[
            (0.15, 1, "0.2"),
            (0.25, 1, "0.3"),
            (0.35, 1, "0.4"),
            (1.0005, 3, "1.001"),
            (0.125, 2, "0.13"),
            (0.125, 1, "0.1"),
            (1.0015, 3, "1.002"),
            (5000.5005, 3, "5000.501"),
            (5000.5005, 1, "5000.5"),
            (0.0005, 3, "0.001"),
            (0.0005, 1, "0.0"),
            (1e-5, 3, "0.000"),
            (0.775, 12, "0.775000000000"),
            (2.5, 3, "2.500"),
            (0.0, 3, "0.000"),
            (60028878.847, 3, "60028878.847"),
            (9.9996, 3, "10.000"),
            (0.96, 1, "1.0"),
            (0.5, 0, "1"),
            (4.444444444444445, 2, "4.44"),
            (1e21, 2, "1000000000000000000000.00"),
            (-0.15, 1, "-0.2"),
        ];
        for &(x, p, want) in cases {
            assert_eq!(java_fixed(x, p), want, "java_fixed({x:?}, {p})");
        }
    }

    #[test]
    fn java_fixed_spells_the_non_finite_values_as_java() {
        assert_eq!(java_fixed(f64::NAN, 3), "NaN");
        assert_eq!(java_fixed(f64::INFINITY, 3), "Infinity");
        assert_eq!(java_fixed(f64::NEG_INFINITY, 3), "-Infinity");
    }

    #[test]
    fn the_sub_bucket_count_of_three_digits_is_2048() {
        assert_eq!(sub_bucket_count(3), 2048);
        assert_eq!(sub_bucket_count(2), 256);
        assert_eq!(sub_bucket_count(0), 2);
    }
}
