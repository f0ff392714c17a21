//! Mean and population standard deviation, shared by the PES and runout metrics
//! (private).

/// Mean and population standard deviation of the `n` values of `values`, by the
/// corrected two-pass algorithm (Chan, Golub & LeVeque, 1983): the mean first, by
/// compensated (Neumaier) summation so that it is correct to about one rounding, then
/// `σ² = (Σd² − (Σd)²/n)/n` with `d = x − mean`. The second term removes what rounding
/// error the mean still has, so a large common offset costs no accuracy beyond that of
/// the samples themselves. `values` is iterated twice; `n` must be its length, > 0.
pub(crate) fn mean_and_population_sigma<I>(values: I, n: usize) -> (f64, f64)
where
    I: Iterator<Item = f64> + Clone,
{
    let n = n as f64;
    let mean = compensated_sum(values.clone()) / n;
    let (sum_d, sum_d2) = values.fold((0.0, 0.0), |(s, s2), x| {
        let d = x - mean;
        (s + d, s2 + d * d)
    });
    // Rounding can make the corrected sum a hair negative for a constant signal.
    let variance = ((sum_d2 - sum_d * sum_d / n) / n).max(0.0);
    (mean, variance.sqrt())
}

/// Neumaier's improved Kahan–Babuška summation: the error is about one rounding of the
/// result, independent of the number of terms for sums without heavy cancellation.
fn compensated_sum(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, compensation) = values.fold((0.0_f64, 0.0_f64), |(sum, c), x| {
        let t = sum + x;
        // Recover the low-order bits lost in `sum + x` from whichever term is smaller.
        let lost = if sum.abs() >= x.abs() {
            (sum - t) + x
        } else {
            (x - t) + sum
        };
        (t, c + lost)
    });
    sum + compensation
}
