//! A small deterministic noise source for the tests (no dependency needed).

/// xorshift64* (Vigna, 2016) with Box–Muller for Gaussian samples.
pub struct Noise {
    state: u64,
    spare: Option<f64>,
}

impl Noise {
    /// A generator from a non-zero seed.
    pub fn new(seed: u64) -> Self {
        assert_ne!(seed, 0, "xorshift needs a non-zero state");
        Self {
            state: seed,
            spare: None,
        }
    }

    fn next_u64(&mut self) -> u64 {
        self.state ^= self.state >> 12;
        self.state ^= self.state << 25;
        self.state ^= self.state >> 27;
        self.state.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// Uniform in (0, 1], never 0 so that `ln` is finite.
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }

    /// Standard normal.
    pub fn gaussian(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let r = (-2.0 * self.uniform().ln()).sqrt();
        let theta = 2.0 * std::f64::consts::PI * self.uniform();
        self.spare = Some(r * theta.sin());
        r * theta.cos()
    }

    /// `n` samples of zero-mean Gaussian noise with standard deviation `sigma`.
    pub fn gaussian_vec(&mut self, n: usize, sigma: f64) -> Vec<f64> {
        (0..n).map(|_| sigma * self.gaussian()).collect()
    }
}

/// Population mean and variance, written out plainly (the naive two-pass formula), as
/// an oracle that shares no code with the library.
pub fn mean_var(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var)
}

#[test]
fn the_noise_source_has_unit_variance_and_zero_mean() {
    // 1e5 samples: the standard error of the mean is 1/√n ≈ 0.0032 and that of the
    // variance √(2/n) ≈ 0.0045; 0.02 is more than 4 standard errors for both.
    let x = Noise::new(7).gaussian_vec(100_000, 1.0);
    let (mean, var) = mean_var(&x);
    assert!(mean.abs() < 0.02, "mean {mean}");
    assert!((var - 1.0).abs() < 0.02, "variance {var}");
}
