//! Speed along a straight run as a function of time, smooth up to snap (docs/model.md §7).
//!
//! A run is flown as a sequence of pieces: cruising at a constant speed (at rest when it is 0),
//! or a ramp from one speed to another along the blend
//!
//!   v(t) = v0 + (v1 − v0)·h(τ/T),  h(u) = 35u⁴ − 84u⁵ + 70u⁶ − 20u⁷,
//!
//! the polynomial of least degree with h(0) = 0, h(1) = 1 and its first three derivatives zero
//! at both ends. Acceleration, jerk and snap are then continuous where pieces meet (all three
//! are zero there), and bounded: |a| ≤ h'(½)·|Δv|/T = (35/16)·|Δv|/T. A ramp of acceleration
//! limit `a` therefore lasts T = (35/16)·|Δv|/a, and covers (v0 + v1)·T/2, since h is
//! symmetric about u = ½.

/// max h'(u), at u = ½.
pub const PEAK: f64 = 35.0 / 16.0;

/// h and its derivatives at u, and ∫₀ᵘ h: `[H, h, h', h'', h''']`.
fn blend(u: f64) -> [f64; 5] {
    let (u2, u3, u4) = (u * u, u * u * u, u * u * u * u);
    let (u5, u6, u7, u8) = (u4 * u, u4 * u2, u4 * u3, u4 * u4);
    [
        7.0 * u5 - 14.0 * u6 + 10.0 * u7 - 2.5 * u8,
        35.0 * u4 - 84.0 * u5 + 70.0 * u6 - 20.0 * u7,
        140.0 * u3 - 420.0 * u4 + 420.0 * u5 - 140.0 * u6,
        420.0 * u2 - 1680.0 * u3 + 2100.0 * u4 - 840.0 * u5,
        840.0 * u - 5040.0 * u2 + 8400.0 * u3 - 4200.0 * u4,
    ]
}

/// Distance along the run [m] and its first four time derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub s: f64,
    pub v: f64,
    pub a: f64,
    pub jerk: f64,
    pub snap: f64,
}

/// One piece: from time `t0` at distance `s0` with speed `v0`, a ramp to `v1` lasting
/// `duration` (0: cruise at `v0`), then cruise at `v1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    pub t0: f64,
    pub s0: f64,
    pub v0: f64,
    pub v1: f64,
    pub duration: f64,
}

impl Piece {
    /// At rest at `s0` from `t0` on.
    pub fn rest(t0: f64, s0: f64) -> Self {
        Self { t0, s0, v0: 0.0, v1: 0.0, duration: 0.0 }
    }

    /// A ramp from `v0` to `v1` under acceleration limit `accel`, starting at `t0`, `s0`.
    pub fn ramp(t0: f64, s0: f64, v0: f64, v1: f64, accel: f64) -> Self {
        Self { t0, s0, v0, v1, duration: ramp_time(v0, v1, accel) }
    }

    /// A ramp from `v` down to rest that ends exactly `distance` further on (its deceleration
    /// is v²·PEAK/(2·distance), within `accel` when `distance` ≥ [`braking_distance`]).
    pub fn stop_within(t0: f64, s0: f64, v: f64, distance: f64) -> Self {
        let duration = if v > 0.0 { 2.0 * distance.max(0.0) / v } else { 0.0 };
        Self { t0, s0, v0: v, v1: 0.0, duration }
    }

    /// When the ramp is over.
    pub fn end_time(&self) -> f64 {
        self.t0 + self.duration
    }

    /// True while ramping at `t`.
    pub fn ramping_at(&self, t: f64) -> bool {
        t < self.end_time()
    }

    pub fn at(&self, t: f64) -> Sample {
        let tau = (t - self.t0).max(0.0);
        let dv = self.v1 - self.v0;
        if tau < self.duration {
            let d = self.duration;
            let [big_h, h, h1, h2, h3] = blend(tau / d);
            Sample {
                s: self.s0 + self.v0 * tau + dv * d * big_h,
                v: self.v0 + dv * h,
                a: dv / d * h1,
                jerk: dv / (d * d) * h2,
                snap: dv / (d * d * d) * h3,
            }
        } else {
            let ramp = (self.v0 + self.v1) / 2.0 * self.duration;
            Sample { s: self.s0 + ramp + self.v1 * (tau - self.duration), v: self.v1, a: 0.0, jerk: 0.0, snap: 0.0 }
        }
    }
}

/// How long a ramp between `v0` and `v1` lasts under acceleration limit `accel` [s].
pub fn ramp_time(v0: f64, v1: f64, accel: f64) -> f64 {
    PEAK * (v1 - v0).abs() / accel
}

/// The distance a ramp from `v` to rest covers under acceleration limit `accel` [m].
pub fn braking_distance(v: f64, accel: f64) -> f64 {
    PEAK * v * v / (2.0 * accel)
}

/// The fastest speed in [v, max_speed] a ramp from `v` may reach when the stop point is
/// `room` ahead, so that after the ramp and up to `slack` seconds of cruising it can still
/// brake in time: ramp + slack·v1 + braking(v1) ≤ room. At least `v`; `v` itself when even
/// holding `v` does not leave that margin.
pub fn reachable_speed(v: f64, room: f64, slack: f64, accel: f64, max_speed: f64) -> f64 {
    // (PEAK/a)·v1² + slack·v1 − (PEAK·v²/(2a) + room) ≤ 0
    let q = PEAK / accel;
    let c = PEAK * v * v / (2.0 * accel) + room;
    let v1 = (-slack + (slack * slack + 4.0 * q * c).sqrt()) / (2.0 * q);
    v1.min(max_speed).max(v)
}

/// The fastest speed that, cruising `slack` seconds and then braking, stops within `room` [m/s]:
/// slack·v + braking(v) = room (0 when `room` ≤ 0).
pub fn sustained_speed(room: f64, slack: f64, accel: f64) -> f64 {
    if room <= 0.0 {
        return 0.0;
    }
    let q = PEAK / (2.0 * accel);
    (-slack + (slack * slack + 4.0 * q * room).sqrt()) / (2.0 * q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_blend_is_flat_to_the_third_derivative_at_both_ends() {
        assert_eq!(blend(0.0), [0.0; 5]);
        let end = blend(1.0);
        assert!((end[0] - 0.5).abs() < 1e-12 && (end[1] - 1.0).abs() < 1e-12);
        for (k, d) in end[2..].iter().enumerate() {
            assert!(d.abs() < 1e-9, "derivative {} at 1 is {d}", k + 1);
        }
        assert!((blend(0.5)[2] - PEAK).abs() < 1e-12);
    }

    #[test]
    fn each_derivative_is_the_rate_of_the_one_before() {
        let p = Piece::ramp(1.0, 2.0, 0.3, 1.7, 4.0);
        let h = 1e-6;
        for k in 1..20 {
            let t = 1.0 + p.duration * k as f64 / 20.0;
            let (a, b, m) = (p.at(t - h), p.at(t + h), p.at(t));
            let rate = |f: fn(&Sample) -> f64| (f(&b) - f(&a)) / (2.0 * h);
            assert!((rate(|s| s.s) - m.v).abs() < 1e-6);
            assert!((rate(|s| s.v) - m.a).abs() < 1e-6);
            assert!((rate(|s| s.a) - m.jerk).abs() < 1e-5);
            assert!((rate(|s| s.jerk) - m.snap).abs() < 1e-3 * m.snap.abs().max(1.0));
        }
    }

    #[test]
    fn a_ramp_keeps_to_its_acceleration_and_covers_its_distance() {
        let accel = 4.905;
        let p = Piece::ramp(0.0, 0.0, 0.0, 2.0, accel);
        let peak = (0..=1000).map(|k| p.at(p.duration * k as f64 / 1000.0).a.abs()).fold(0.0, f64::max);
        assert!(peak <= accel * (1.0 + 1e-9) && peak > accel * 0.999, "{peak}");
        let end = p.at(p.duration);
        assert!((end.s - p.duration).abs() < 1e-12 && end.v == 2.0);
        assert!((braking_distance(2.0, accel) - end.s).abs() < 1e-12, "accelerating and braking are mirror images");
        let after = p.at(p.duration + 0.5);
        assert!((after.s - end.s - 1.0).abs() < 1e-12 && after.a == 0.0);
    }

    #[test]
    fn stopping_within_a_distance_ends_there_at_rest() {
        let p = Piece::stop_within(3.0, 1.0, 1.5, 0.8);
        let end = p.at(p.end_time() + 1.0);
        assert!((end.s - 1.8).abs() < 1e-12 && end.v == 0.0);
        assert!((0..=100).all(|k| p.at(3.0 + p.duration * k as f64 / 100.0).v >= -1e-12));
        // Already at rest there is nothing to stop: no ramp, and it stays where it is.
        let still = Piece::stop_within(3.0, 1.0, 0.0, 0.8);
        assert!(!still.ramping_at(3.0), "{still:?}");
        assert_eq!((still.at(10.0).s, still.at(10.0).v), (1.0, 0.0));
    }

    #[test]
    fn a_ramp_is_over_at_its_end_time_and_a_rest_never_ramps() {
        let p = Piece::ramp(2.0, 0.0, 0.0, 1.0, 4.905);
        assert!(p.ramping_at(2.0) && p.ramping_at(p.end_time() - 1e-9));
        assert!(!p.ramping_at(p.end_time()), "over at {}", p.end_time());
        assert!(!Piece::rest(2.0, 0.0).ramping_at(2.0));
    }

    #[test]
    fn the_reachable_speed_leaves_room_to_brake() {
        let (accel, slack) = (4.905, 0.01);
        for (v, room) in [(0.0, 1.0), (0.5, 1.0), (1.0, 3.0), (0.0, 0.01)] {
            let v1 = reachable_speed(v, room, slack, accel, 10.0);
            let used = (v + v1) / 2.0 * ramp_time(v, v1, accel) + slack * v1 + braking_distance(v1, accel);
            assert!(used <= room + 1e-9, "{v} {room}: {v1} uses {used}");
            if v1 > v {
                assert!(used > room - 1e-9, "{v} {room}: {v1} is not the fastest");
            }
        }
        assert_eq!(reachable_speed(0.0, 100.0, slack, accel, 2.0), 2.0);
        assert_eq!(reachable_speed(1.0, 0.0, slack, accel, 2.0), 1.0, "never slower than now");
    }

    #[test]
    fn the_sustained_speed_brakes_within_its_room() {
        let (accel, slack) = (4.905, 0.03);
        for room in [0.1, 0.415, 1.0, 2.5] {
            let v = sustained_speed(room, slack, accel);
            assert!((slack * v + braking_distance(v, accel) - room).abs() < 1e-12, "{room}: {v}");
        }
        assert_eq!(sustained_speed(0.0, slack, accel), 0.0);
        assert_eq!(sustained_speed(-1.0, slack, accel), 0.0);
    }
}
