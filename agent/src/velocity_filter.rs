//! The first-order low-pass an agent runs on its velocity estimate when `[controller]
//! velocity_filter` is above zero (docs/model.md §10): v̄ₖ = v̄ₖ₋₁ + α (v̂ₖ − v̄ₖ₋₁) with
//! α = 1 − e^(−dt/τ), the exact discretisation of τ dv̄/dt = v̂ − v̄ for a velocity held over each
//! control period dt. It starts from the first estimate. The controller's velocity gain
//! multiplies white velocity noise straight into the commanded force, and the attitude loop into
//! moments that saturate the rotors; filtered, that noise shrinks by √(α/(2 − α)).

use nalgebra::Vector3;

#[derive(Debug, Clone, PartialEq)]
pub struct VelocityFilter {
    alpha: f64,
    value: Option<Vector3<f64>>,
}

impl VelocityFilter {
    /// A filter of time constant `tau` [s] (> 0) sampled every `dt` [s].
    pub fn new(tau: f64, dt: f64) -> Self {
        Self { alpha: 1.0 - (-dt / tau).exp(), value: None }
    }

    /// The filtered velocity after the estimate `v` [m/s]. A non-finite estimate is passed on
    /// and leaves the filter as it was.
    pub fn filter(&mut self, v: Vector3<f64>) -> Vector3<f64> {
        if !v.iter().all(|c| c.is_finite()) {
            return v;
        }
        let next = match self.value {
            None => v,
            Some(last) => last + (v - last) * self.alpha,
        };
        self.value = Some(next);
        next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_starts_at_the_first_estimate_and_follows_a_step_like_exp() {
        let mut f = VelocityFilter::new(0.05, 0.01);
        let start = Vector3::new(1.0, -2.0, 0.5);
        assert_eq!(f.filter(start), start);
        let target = Vector3::new(2.0, -2.0, 0.5);
        let mut v = start;
        for _ in 0..5 {
            v = f.filter(target);
        }
        // After 5 ticks = τ: 1 − e^(−1) of the step.
        assert!((v.x - (1.0 + 1.0 - (-1.0f64).exp())).abs() < 1e-12, "{v}");
        assert_eq!((v.y, v.z), (-2.0, 0.5));
    }

    #[test]
    fn white_noise_shrinks_by_the_documented_factor() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut f = VelocityFilter::new(0.05, 0.01);
        let alpha: f64 = 1.0 - (-0.2f64).exp();
        let n = 200_000;
        let var =
            (0..n).map(|_| f.filter(Vector3::new(StandardNormal.sample(&mut rng), 0.0, 0.0)).x.powi(2)).sum::<f64>()
                / n as f64;
        let expected = alpha / (2.0 - alpha);
        assert!((var / expected - 1.0).abs() < 0.03, "variance {var}, expected {expected}");
        assert!((expected.sqrt() - 0.316).abs() < 0.001, "about a third: {}", expected.sqrt());
    }

    #[test]
    fn a_non_finite_estimate_passes_and_is_forgotten() {
        let mut f = VelocityFilter::new(0.05, 0.01);
        f.filter(Vector3::new(1.0, 0.0, 0.0));
        assert!(f.filter(Vector3::new(f64::NAN, 0.0, 0.0)).x.is_nan());
        assert_eq!(f.filter(Vector3::new(1.0, 0.0, 0.0)), Vector3::new(1.0, 0.0, 0.0));
    }
}
