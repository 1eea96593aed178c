//! A seeded gust field over space and time (docs/model.md §8.2).
//!
//! Each component of the gust velocity is an independent random field
//!
//! ```text
//! g(x, t) = σ √(2/N) Σₙ cos(kₙ · (x − U t) − ωₙ t + φₙ)
//! ```
//!
//! a sum of N random Fourier modes (spectral synthesis, as in Kraichnan 1970). The wave
//! vectors kₙ are drawn (stratified in |k|) from the multivariate Cauchy law of scale 1/L, whose characteristic
//! function is exp(−|r|/L): over the draw, two points r apart have gusts correlated by
//! exp(−|r|/L), the exponential correlation of the Dryden model's longitudinal component
//! (MIL-HDBK-1797), here along every direction. The mean wind U carries the pattern along
//! (Taylor's frozen turbulence), and each mode also drifts with a frequency ωₙ drawn from the
//! Cauchy law of scale σ/L, so that at a fixed point in still mean air the gusts decorrelate as
//! exp(−σ|τ|/L), over an eddy's turnover time L/σ. The phases φₙ are uniform. Each component's
//! variance is σ² over a long stretch of space or time, exactly in expectation.
//!
//! Simplifications: the three components are independent (a real turbulent field is
//! divergence-free, its transverse correlation differs from the longitudinal one), and the
//! intensity is the same along every axis.

use nalgebra::Vector3;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The ChaCha stream of the scenario's seed the gust modes are drawn from (stream 1 draws the
/// random obstacles).
pub const GUST_STREAM: u64 = 2;

/// Fourier modes per component: enough for the sample σ and correlation length of one draw to be
/// within a few per cent of the requested ones.
pub const MODES: usize = 128;

#[derive(Debug, Clone, PartialEq)]
struct Mode {
    k: Vector3<f64>,
    omega: f64,
    phase: f64,
}

/// The gusts of one run: mean wind plus three fields of [`MODES`] modes each.
#[derive(Debug, Clone, PartialEq)]
pub struct GustField {
    mean: Vector3<f64>,
    /// The wind rises linearly over this long from t = 0 [s]; 0: full from the start.
    rise: f64,
    /// σ √(2/N) [m/s].
    amplitude: f64,
    modes: [Vec<Mode>; 3],
}

impl GustField {
    /// The wind `mean` [m/s] with gusts of intensity `sigma` [m/s] and correlation length
    /// `length` [m] (> 0), drawn from `seed`. With `sigma` = 0 the wind is steady.
    pub fn new(mean: Vector3<f64>, sigma: f64, length: f64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(GUST_STREAM);
        let modes_of = |rng: &mut ChaCha8Rng| -> Vec<Mode> {
            if sigma == 0.0 {
                return Vec::new();
            }
            // Stratified draws: mode n takes its |k| and its ω from the n-th and the π(n)-th of N
            // equal-probability slices of their laws (π a random permutation), so that one draw
            // already covers every scale; each direction k/|k| is uniform on the sphere.
            let mut slices: Vec<usize> = (0..MODES).collect();
            slices.shuffle(rng);
            (0..MODES)
                .map(|n| {
                    let u = (n as f64 + rng.gen::<f64>()) / MODES as f64;
                    let direction = loop {
                        let z = Vector3::<f64>::from_fn(|_, _| StandardNormal.sample(rng));
                        if let Some(d) = z.try_normalize(1e-9) {
                            break d;
                        }
                    };
                    let k = direction * (cauchy_radius(u) / length);
                    let v = (slices[n] as f64 + rng.gen::<f64>()) / MODES as f64;
                    let omega = sigma / length * (std::f64::consts::PI * (v - 0.5)).tan();
                    Mode { k, omega, phase: rng.gen_range(0.0..std::f64::consts::TAU) }
                })
                .collect()
        };
        let modes = [modes_of(&mut rng), modes_of(&mut rng), modes_of(&mut rng)];
        Self { mean, rise: 0.0, amplitude: sigma * (2.0 / MODES as f64).sqrt(), modes }
    }

    /// The same field rising linearly from still air at t = 0 to full strength at `rise` [s] (≥ 0).
    pub fn rising_over(self, rise: f64) -> Self {
        Self { rise, ..self }
    }

    /// The mean wind [m/s].
    pub fn mean(&self) -> Vector3<f64> {
        self.mean
    }

    /// The wind at `x` [m] at time `t` [s]: mean plus gust [m/s].
    pub fn velocity(&self, x: &Vector3<f64>, t: f64) -> Vector3<f64> {
        let carried = x - self.mean * t;
        let gust = |modes: &[Mode]| -> f64 {
            modes.iter().map(|m| (m.k.dot(&carried) - m.omega * t + m.phase).cos()).sum::<f64>() * self.amplitude
        };
        let full = self.mean + Vector3::new(gust(&self.modes[0]), gust(&self.modes[1]), gust(&self.modes[2]));
        if t < self.rise {
            full * (t / self.rise)
        } else {
            full
        }
    }
}

/// The `u`-quantile (0 < u < 1) of |k|·L for k from the 3-D Cauchy law of scale 1/L, whose
/// radial distribution function is F(q) = (2/π)(atan q − q/(1 + q²)); by bisection.
fn cauchy_radius(u: f64) -> f64 {
    let cdf = |q: f64| std::f64::consts::FRAC_2_PI * (q.atan() - q / (1.0 + q * q));
    let (mut lo, mut hi) = (0.0, 1.0);
    while cdf(hi) < u {
        hi *= 2.0;
    }
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) < u {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    const PINNED: [f64; 3] = [2.6868402143219585, -0.45381604670886905, -0.40928057862422695];

    /// The sample standard deviation of each component and the sample correlation at each lag
    /// of `lags` along `direction`, over `samples` points spaced `spacing` apart.
    fn statistics(
        field: &GustField,
        direction: Vector3<f64>,
        spacing: f64,
        samples: usize,
        lags: &[usize],
    ) -> (Vector3<f64>, Vec<f64>) {
        let points: Vec<Vector3<f64>> = (0..samples + lags.iter().max().unwrap())
            .map(|i| field.velocity(&(direction * (i as f64 * spacing)), 0.0) - field.mean())
            .collect();
        let sigma = Vector3::from_fn(|c, _| {
            (points[..samples].iter().map(|p| p[c] * p[c]).sum::<f64>() / samples as f64).sqrt()
        });
        let var = sigma.map(|s| s * s).sum();
        let correlation = lags
            .iter()
            .map(|&lag| (0..samples).map(|i| points[i].dot(&points[i + lag])).sum::<f64>() / samples as f64 / var)
            .collect();
        (sigma, correlation)
    }

    #[test]
    fn the_gusts_have_the_requested_intensity_and_correlation_length() {
        let (sigma, length) = (1.5, 2.0);
        for seed in [7, 8, 9] {
            let field = GustField::new(Vector3::new(2.0, 0.0, 0.0), sigma, length, seed);
            // 20 000 points 0.25 m apart: 2500 correlation lengths along a skew line.
            let direction = Vector3::new(1.0, 0.7, 0.3).normalize();
            let (s, rho) = statistics(&field, direction, 0.25, 20_000, &[0, 4, 8, 16]);
            for c in 0..3 {
                assert!((s[c] / sigma - 1.0).abs() < 0.1, "seed {seed}: σ of component {c} is {} for {sigma}", s[c]);
            }
            // The correlation length from ρ(r) = exp(−r/L) at r = 1, 2 and 4 m.
            for (r, rho) in [1.0, 2.0, 4.0].iter().zip(&rho[1..]) {
                let l: f64 = -r / rho.ln();
                eprintln!("seed {seed}: σ = {s:.3?}, ρ({r} m) = {rho:.3}: L = {l:.3} m");
                assert!((l / length - 1.0).abs() < 0.1, "seed {seed}: L from ρ({r}) is {l} for {length}");
            }
        }
    }

    #[test]
    fn the_radius_quantiles_invert_the_distribution_function() {
        let cdf = |q: f64| std::f64::consts::FRAC_2_PI * (q.atan() - q / (1.0 + q * q));
        for u in [1e-6, 0.1, 0.5, 0.9, 0.999] {
            assert!((cdf(cauchy_radius(u)) - u).abs() < 1e-12, "{u}");
        }
        // The median of |k|·L: F(q) = ½ at q ≈ 2.2644.
        assert!((cauchy_radius(0.5) - 2.26444).abs() < 1e-4, "{}", cauchy_radius(0.5));
    }

    #[test]
    fn at_a_point_the_gusts_vary_in_time_with_the_same_intensity() {
        let field = GustField::new(Vector3::zeros(), 1.0, 2.0, 7);
        let x = Vector3::new(3.0, 4.0, 2.0);
        // Turnover time L/σ = 2 s; 4000 s sampled every 0.5 s.
        let n = 8000;
        let g: Vec<Vector3<f64>> = (0..n).map(|i| field.velocity(&x, i as f64 * 0.5)).collect();
        let var = g.iter().map(|v| v.norm_squared()).sum::<f64>() / n as f64 / 3.0;
        assert!((var.sqrt() - 1.0).abs() < 0.1, "σ in time {}", var.sqrt());
        let lag = 4; // 2 s: exp(−1)
        let rho = (0..n - lag).map(|i| g[i].dot(&g[i + lag])).sum::<f64>() / (n - lag) as f64 / (3.0 * var);
        assert!((rho - (-1.0f64).exp()).abs() < 0.08, "ρ(L/σ) = {rho}");
    }

    #[test]
    fn a_steady_wind_is_its_mean_everywhere_and_the_draw_follows_the_seed() {
        let mean = Vector3::new(4.0, -1.0, 0.0);
        let steady = GustField::new(mean, 0.0, 2.0, 7);
        assert_eq!(steady.velocity(&Vector3::new(1.0, 2.0, 3.0), 17.0), mean);
        let x = Vector3::new(1.0, 2.0, 3.0);
        let a = GustField::new(mean, 1.0, 2.0, 7);
        assert_eq!(a, GustField::new(mean, 1.0, 2.0, 7), "same seed, same field");
        assert_ne!(
            a.velocity(&x, 1.0),
            GustField::new(mean, 1.0, 2.0, 8).velocity(&x, 1.0),
            "another seed, another field"
        );
        assert_ne!(a.velocity(&x, 1.0), a.velocity(&(x + Vector3::new(0.5, 0.0, 0.0)), 1.0), "it varies in space");
    }

    #[test]
    fn the_draw_is_pinned() {
        // The same file gives the same gusts on every run: a change of the draw shows here.
        let field = GustField::new(Vector3::new(2.0, 0.0, 0.0), 1.0, 2.0, 7);
        let v = field.velocity(&Vector3::new(1.0, 2.0, 3.0), 4.5);
        assert_eq!(v.as_slice(), &PINNED);
    }

    #[test]
    fn a_rising_wind_grows_linearly_to_the_full_field() {
        let full = GustField::new(Vector3::new(4.0, 0.0, 0.0), 1.0, 2.0, 7);
        let rising = full.clone().rising_over(10.0);
        let x = Vector3::new(1.0, 2.0, 3.0);
        assert_eq!(rising.velocity(&x, 0.0), Vector3::zeros(), "still air at the start");
        assert!((rising.velocity(&x, 2.5) - full.velocity(&x, 2.5) * 0.25).norm() < 1e-12);
        assert_eq!(rising.velocity(&x, 10.0), full.velocity(&x, 10.0));
        assert_eq!(rising.velocity(&x, 12.0), full.velocity(&x, 12.0));
        let instant = full.clone().rising_over(0.0);
        assert_eq!(instant.velocity(&x, 0.0), full.velocity(&x, 0.0), "no rise: full at once");
    }

    #[test]
    fn the_mean_wind_carries_the_gust_pattern_along() {
        // With a frozen pattern (σ → 0 drift) a point downstream sees later what a point upstream saw.
        let mean = Vector3::new(3.0, 0.0, 0.0);
        let field = GustField::new(mean, 1e-9, 2.0, 7);
        let scaled = |v: Vector3<f64>| (v - mean) / 1e-9;
        let here = scaled(field.velocity(&Vector3::new(1.0, 1.0, 1.0), 0.0));
        let there = scaled(field.velocity(&Vector3::new(4.0, 1.0, 1.0), 1.0));
        assert!((here - there).norm() < 1e-6 * here.norm().max(1.0), "{here} vs {there}");
    }
}
