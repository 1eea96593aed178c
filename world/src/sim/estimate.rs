//! What each agent is told of its own state when `[estimate]` asks for noise (docs/model.md
//! §10): the true state with white Gaussian errors, drawn afresh every tick.
//!
//! ```text
//! x̂ = x + n_x     v̂ = v + n_v     R̂ = R exp(n̂_R)     Ω̂ = Ω + n_Ω
//! ```
//!
//! each n a vector of three independent N(0, σ²) with the table's σ (n_R a rotation vector in
//! body axes). The errors of UAV i at tick k come from ChaCha8 seeded with the scenario's seed,
//! on stream [`STREAM_BASE`] + i, from word k · [`WORDS_PER_TICK`]: a function of (seed, i, k)
//! alone, so both engines and every rerun give the same bytes however often an observation is
//! built. Neighbours are observed without error; the world integrates and checks the true state.

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use swarm_common::geometry::so3_exp;
use swarm_common::params::EstimateParams;
use swarm_common::state::RigidBodyState;

/// The ChaCha stream of UAV 0's errors; UAV i draws from `STREAM_BASE + i` (streams 1 and 2
/// draw the random obstacles and the gusts).
pub const STREAM_BASE: u64 = 1 << 32;

/// Words of the stream set aside per tick: 12 normals take about 24.
pub const WORDS_PER_TICK: u128 = 256;

#[derive(Debug, Clone, PartialEq)]
pub struct Estimator {
    sigma: EstimateParams,
    seed: u64,
}

impl Estimator {
    pub fn new(sigma: EstimateParams, seed: u64) -> Self {
        Self { sigma, seed }
    }

    /// Whether `[estimate] record` asks for `estimates.csv`.
    pub fn records(&self) -> bool {
        self.sigma.record
    }

    /// UAV `id`'s estimate of `truth` at tick `tick`.
    pub fn estimate(&self, id: usize, tick: u64, truth: &RigidBodyState) -> RigidBodyState {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(STREAM_BASE + id as u64);
        rng.set_word_pos(tick as u128 * WORDS_PER_TICK);
        let mut noise = |sigma: f64| -> Vector3<f64> {
            let n = Vector3::from_fn(|_, _| StandardNormal.sample(&mut rng));
            n * sigma
        };
        let s = &self.sigma;
        let (nx, nv, nr, nw) = (noise(s.position), noise(s.velocity), noise(s.attitude), noise(s.rate));
        RigidBodyState { x: truth.x + nx, v: truth.v + nv, r: truth.r * so3_exp(&nr), omega: truth.omega + nw }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_common::geometry::{orthogonality_error, vee};

    fn sigma() -> EstimateParams {
        EstimateParams { position: 0.01, velocity: 0.02, attitude: 0.005, rate: 0.03, record: false }
    }

    #[test]
    fn the_errors_have_the_requested_spread_and_no_bias() {
        let est = Estimator::new(sigma(), 7);
        let truth = RigidBodyState::at_rest(Vector3::new(1.0, 2.0, 3.0));
        let n = 20_000;
        let mut sums = [Vector3::zeros(); 4];
        let mut squares = [0.0; 4];
        for k in 0..n {
            let e = est.estimate(3, k, &truth);
            let errors = [
                e.x - truth.x,
                e.v - truth.v,
                vee(&(truth.r.transpose() * e.r - e.r.transpose() * truth.r)) * 0.5,
                e.omega,
            ];
            assert!(orthogonality_error(&e.r) < 1e-14);
            for (a, err) in errors.iter().enumerate() {
                sums[a] += err;
                squares[a] += err.norm_squared();
            }
        }
        let wanted = [0.01, 0.02, 0.005, 0.03];
        for a in 0..4 {
            let sd = (squares[a] / (3.0 * n as f64)).sqrt();
            let bias = sums[a].norm() / n as f64;
            eprintln!("quantity {a}: σ {sd:.5} for {}, bias {bias:.2e}", wanted[a]);
            assert!((sd / wanted[a] - 1.0).abs() < 0.03, "quantity {a}: σ {sd}");
            assert!(bias < 0.05 * wanted[a], "quantity {a}: bias {bias}");
        }
    }

    #[test]
    fn the_same_seed_uav_and_tick_give_the_same_estimate_and_others_do_not() {
        let est = Estimator::new(sigma(), 7);
        let truth = RigidBodyState::at_rest(Vector3::new(1.0, 2.0, 3.0));
        let a = est.estimate(3, 100, &truth);
        assert_eq!(a, est.estimate(3, 100, &truth), "asked twice: the same");
        assert_eq!(a, Estimator::new(sigma(), 7).estimate(3, 100, &truth), "another estimator, same seed");
        assert_ne!(a, est.estimate(3, 101, &truth), "next tick");
        assert_ne!(a, est.estimate(4, 100, &truth), "another UAV");
        assert_ne!(a, Estimator::new(sigma(), 8).estimate(3, 100, &truth), "another seed");
    }

    #[test]
    fn the_draw_is_pinned() {
        // A function of (seed, UAV, tick) alone: a change of the stream layout shows here.
        let est = Estimator::new(sigma(), 7);
        let truth = RigidBodyState {
            omega: Vector3::new(0.1, 0.2, 0.3),
            ..RigidBodyState::at_rest(Vector3::new(1.0, 2.0, 3.0))
        };
        let e = est.estimate(3, 100, &truth);
        assert_eq!(e.x.as_slice(), &PINNED_X);
        assert_eq!(e.v.as_slice(), &PINNED_V);
        assert_eq!(e.omega.as_slice(), &PINNED_OMEGA);
    }

    const PINNED_X: [f64; 3] = [0.9893660861196598, 1.9885393446217368, 3.0039308460724365];
    const PINNED_V: [f64; 3] = [-0.0019279694721180572, -0.015331580499576176, -0.04086270139780965];
    const PINNED_OMEGA: [f64; 3] = [0.08562843370588835, 0.20301906778397272, 0.3026095166109243];

    #[test]
    fn zero_sigma_is_the_truth() {
        let est = Estimator::new(EstimateParams::default(), 7);
        let truth = RigidBodyState {
            omega: Vector3::new(0.1, 0.2, 0.3),
            ..RigidBodyState::at_rest(Vector3::new(1.0, 2.0, 3.0))
        };
        assert_eq!(est.estimate(0, 5, &truth), truth);
    }
}
