//! Yaw given up first (docs/model.md §9): when the rotors cannot produce a command's thrust,
//! roll and pitch moments and yaw moment all at once, the agent lowers the yaw moment to what
//! they can give with the other three, as flight stacks' mixers do (PX4's mixer desaturates yaw
//! before roll and pitch). The default vehicle needs it: its rotors' torque coefficient
//! (c_τf = 8·10⁻⁴ m) gives it under 0.04 N·m of yaw at hover, while the attitude gain k_R = 50
//! asks 0.05 N·m for a yaw error of one milliradian, which the second-order coupling of roll
//! and pitch errors of 0.03 rad (what 2 cm/s of velocity noise tilts b3c by) already makes. Left
//! to the plant's clamping, such a yaw command takes two rotors to zero and two to their limit,
//! and roll and pitch are lost.
//!
//! With the allocation of docs/model.md §3, rotor i gives f_i = b_i + s_i y with b_i the share of
//! thrust, roll and pitch, s = (−1, +1, −1, +1) and y = M3 / (4 c_τf). Each rotor's range
//! [floor, f_max] bounds y to an interval; the yaw kept is the desired y clamped into their
//! intersection with [0, y] (yaw is only ever lowered), or zero when that is empty: when thrust,
//! roll and pitch alone leave the range, or only more yaw or yaw of the other sense would fit.

use nalgebra::Vector3;

use crate::params::VehicleParams;
use crate::state::Wrench;

/// `command` with its yaw moment lowered, keeping its sign, to the largest the rotors of
/// `vehicle` can produce alongside its thrust and roll and pitch moments; unchanged when they
/// can produce it all.
pub fn limit_yaw(command: &Wrench, vehicle: &VehicleParams) -> Wrench {
    let d = vehicle.arm;
    let c = vehicle.torque_coeff;
    let limit = vehicle.rotor_limit();
    let floor = if vehicle.reversible_rotors { -limit } else { 0.0 };
    let (f, m) = (command.thrust, command.moment);
    let base =
        [f / 4.0 - m.y / (2.0 * d), f / 4.0 + m.x / (2.0 * d), f / 4.0 + m.y / (2.0 * d), f / 4.0 - m.x / (2.0 * d)];
    let sign = [-1.0, 1.0, -1.0, 1.0];
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for (b, s) in base.iter().zip(sign) {
        // floor ≤ b + s y ≤ limit
        let (a, z) = ((floor - b) * s, (limit - b) * s);
        lo = lo.max(a.min(z));
        hi = hi.min(a.max(z));
    }
    let wanted = m.z / (4.0 * c);
    // Yaw is only ever lowered, never added nor turned round: the yaws that may be kept lie between
    // 0 and the one asked for. None of them fitting (thrust, roll and pitch alone leave the range,
    // or only more yaw, or yaw of the other sense, would fit): no yaw, and the plant clamps the rest.
    let (lo, hi) = (lo.max(wanted.min(0.0)), hi.min(wanted.max(0.0)));
    let kept = if lo <= hi { wanted.clamp(lo, hi) } else { 0.0 };
    if kept == wanted {
        return *command;
    }
    Wrench { thrust: f, moment: Vector3::new(m.x, m.y, 4.0 * c * kept) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::GRAVITY;

    fn rotors(w: &Wrench, v: &VehicleParams) -> [f64; 4] {
        let (d, c) = (v.arm, v.torque_coeff);
        let (f, m) = (w.thrust, w.moment);
        let y = m.z / (4.0 * c);
        [
            f / 4.0 - m.y / (2.0 * d) - y,
            f / 4.0 + m.x / (2.0 * d) + y,
            f / 4.0 + m.y / (2.0 * d) - y,
            f / 4.0 - m.x / (2.0 * d) + y,
        ]
    }

    #[test]
    fn a_command_the_rotors_can_give_is_unchanged() {
        let v = VehicleParams::default();
        let w = Wrench { thrust: v.mass * GRAVITY, moment: Vector3::new(0.5, -0.3, 0.01) };
        assert_eq!(limit_yaw(&w, &v), w);
    }

    #[test]
    fn too_much_yaw_is_cut_to_what_the_rotors_give_and_roll_pitch_thrust_stay() {
        let v = VehicleParams::default();
        let hover = v.mass * GRAVITY;
        for yaw in [0.2, -0.2, 5.0] {
            let w = Wrench { thrust: hover, moment: Vector3::new(1.0, -0.5, yaw) };
            let out = limit_yaw(&w, &v);
            assert_eq!((out.thrust, out.moment.x, out.moment.y), (w.thrust, w.moment.x, w.moment.y));
            assert!(out.moment.z.abs() < yaw.abs() && out.moment.z * yaw > 0.0, "{yaw}: {}", out.moment.z);
            let r = rotors(&out, &v);
            let (lo, hi) = r.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &f| (a.min(f), b.max(f)));
            assert!(lo >= -1e-9 && hi <= v.rotor_limit() + 1e-9, "{r:?}");
            assert!(lo.abs() < 1e-9 || (hi - v.rotor_limit()).abs() < 1e-9, "a rotor at its bound: {r:?}");
        }
    }

    /// The rotor thrusts of `w` from the allocation built from the rotors' positions and spins
    /// (docs/model.md §3), inverted numerically: independent of `limit_yaw`'s closed form.
    fn allocated(w: &Wrench, v: &VehicleParams) -> [f64; 4] {
        use nalgebra::{Matrix4, Vector4};
        let (d, c) = (v.arm, v.torque_coeff);
        let rotors = [(d, 0.0, -1.0), (0.0, d, 1.0), (-d, 0.0, -1.0), (0.0, -d, 1.0)];
        let mut a = Matrix4::zeros();
        for (i, (x, y, spin)) in rotors.iter().enumerate() {
            let moment = Vector3::new(*x, *y, 0.0).cross(&Vector3::z()) + Vector3::z() * (spin * c);
            a.set_column(i, &Vector4::new(1.0, moment.x, moment.y, moment.z));
        }
        let f = a.try_inverse().unwrap() * Vector4::new(w.thrust, w.moment.x, w.moment.y, w.moment.z);
        [f[0], f[1], f[2], f[3]]
    }

    fn feasible(w: &Wrench, v: &VehicleParams) -> bool {
        let floor = if v.reversible_rotors { -v.rotor_limit() } else { 0.0 };
        allocated(w, v).iter().all(|&f| f >= floor - 1e-9 && f <= v.rotor_limit() + 1e-9)
    }

    #[test]
    fn the_yaw_kept_is_the_largest_the_rotors_can_give_for_every_rotor_at_its_bound() {
        let hover = VehicleParams::default().mass * crate::GRAVITY;
        for v in [VehicleParams::default(), VehicleParams { reversible_rotors: true, ..VehicleParams::default() }] {
            for (f, mx, my) in [
                (hover, 1.5, 0.0),
                (hover, -1.5, 0.0),
                (hover, 0.0, 1.5),
                (hover, 0.0, -1.5),
                (0.4 * hover, 0.7, -0.3),
                (1.8 * hover, -0.4, 0.9),
                (hover, 0.0, 0.0),
            ] {
                for yaw in [0.3, -0.3, 0.05, -0.05] {
                    let w = Wrench { thrust: f, moment: Vector3::new(mx, my, yaw) };
                    let out = limit_yaw(&w, &v);
                    assert_eq!((out.thrust, out.moment.x, out.moment.y), (f, mx, my));
                    assert!(feasible(&out, &v), "{w:?} → {out:?}: {:?}", allocated(&out, &v));
                    if feasible(&w, &v) {
                        assert_eq!(out, w, "feasible as asked");
                        continue;
                    }
                    // Any more yaw of the same sign is beyond the rotors.
                    let more = Wrench { moment: Vector3::new(mx, my, out.moment.z + yaw.signum() * 1e-6), ..out };
                    assert!(!feasible(&more, &v), "{w:?}: {} is not the most yaw", out.moment.z);
                    assert!(out.moment.z * yaw >= 0.0 && out.moment.z.abs() < yaw.abs());
                }
            }
        }
    }

    #[test]
    fn yaw_is_never_added_nor_turned_round() {
        let v = VehicleParams::default();
        let d = v.arm;
        // Rotor 2 over its limit by 0.4 N unless some yaw of the negative sense is added; rotor 4,
        // 1 and 3 well inside: the interval of yaws that fit holds negative ones only.
        let (quarter, over) = (20.0, v.rotor_limit() + 0.4 - 20.0);
        let base = Wrench { thrust: 4.0 * quarter, moment: Vector3::new(2.0 * d * over, 0.0, 0.0) };
        assert!(!feasible(&base, &v), "{:?}", allocated(&base, &v));
        assert_eq!(limit_yaw(&base, &v), base, "no yaw asked for: none added");
        let positive = Wrench { moment: Vector3::new(base.moment.x, 0.0, 0.001), ..base };
        assert_eq!(limit_yaw(&positive, &v).moment.z, 0.0, "not turned round");
        // 1 mN·m the other way is too little to fit (0.4 N on rotor 2 is 1.28 mN·m): not raised.
        let negative = Wrench { moment: Vector3::new(base.moment.x, 0.0, -0.001), ..base };
        assert_eq!(limit_yaw(&negative, &v).moment.z, 0.0, "not raised");
        let enough = Wrench { moment: Vector3::new(base.moment.x, 0.0, -0.002), ..base };
        assert_eq!(limit_yaw(&enough, &v), enough, "asked for, and enough to fit");
    }

    #[test]
    fn no_yaw_when_roll_and_pitch_already_saturate() {
        let v = VehicleParams::default();
        let w = Wrench { thrust: 10.0, moment: Vector3::new(4.0, 0.0, 0.1) };
        assert_eq!(limit_yaw(&w, &v).moment, Vector3::new(4.0, 0.0, 0.0));
    }
}
