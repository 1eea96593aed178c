//! The air the UAVs fly in (docs/model.md §8): a mean wind with seeded gusts ([`gusts`]), the
//! airframe's drag through it ([`drag`]) and the rotor wake of a UAV above another
//! ([`downwash`]). Sans-io like the physics: the world asks, once per control tick, for the air's
//! velocity at every UAV, and the integrator turns it into a drag force at every stage.
//!
//! A scenario without air ([`Scenario::has_air`]) builds none of this, and its UAVs are
//! integrated exactly as the paper's model says.

pub mod downwash;
pub mod drag;
pub mod gusts;

use nalgebra::Vector3;
use swarm_common::scenario::Scenario;
use swarm_common::state::RigidBodyState;

use downwash::Downwash;
use drag::Drag;
use gusts::GustField;

/// The air of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Air {
    wind: GustField,
    drag: Drag,
    downwash: Option<Downwash>,
}

impl Air {
    /// The air of `scenario`, or `None` when it has none.
    pub fn of(scenario: &Scenario) -> Option<Self> {
        if !scenario.has_air() {
            return None;
        }
        let wind = scenario.wind_or_still();
        let v = &scenario.vehicle;
        Some(Self {
            wind: GustField::new(Vector3::from(wind.mean), wind.gust, wind.gust_length, scenario.seed)
                .rising_over(wind.rise),
            drag: Drag::new(v.drag_area_or_default(), wind.density),
            downwash: v.downwash.then(|| Downwash::new(v.disc_area(), wind.density)),
        })
    }

    /// The airframe's drag (the same for every UAV of a scenario).
    pub fn drag(&self) -> &Drag {
        &self.drag
    }

    /// The air's velocity [m/s] at every UAV of `states` at time `t` [s]: the wind there plus
    /// the wakes of the UAVs above it, each producing the thrust `thrusts[i]` [N] (0 for a UAV
    /// whose rotors are idle).
    pub fn velocities(&self, states: &[RigidBodyState], thrusts: &[f64], t: f64) -> Vec<Vector3<f64>> {
        states
            .iter()
            .enumerate()
            .map(|(j, s)| {
                let mut air = self.wind.velocity(&s.x, t);
                if let Some(wake) = &self.downwash {
                    let down: f64 = states
                        .iter()
                        .zip(thrusts)
                        .enumerate()
                        .filter(|&(i, _)| i != j)
                        .map(|(_, (above, &thrust))| wake.speed(&above.x, thrust, &s.x))
                        .sum();
                    air.z -= down;
                }
                air
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(extra: &str) -> Scenario {
        Scenario::from_toml_str(&format!(
            "{extra}\n[[uav]]\nstart = [5, 5, 6]\ngoal = [5, 5, 6]\n[[uav]]\nstart = [5, 5, 5]\ngoal = [5, 5, 5]\n"
        ))
        .unwrap()
    }

    #[test]
    fn still_air_builds_no_air_model() {
        assert_eq!(Air::of(&scenario("")), None);
        assert_eq!(Air::of(&scenario("[vehicle]\ndownwash = false")), None);
        assert!(Air::of(&scenario("[wind]")).is_some(), "a [wind] table, even empty, means air and drag");
        assert!(Air::of(&scenario("[vehicle]\ndrag_area = [0.1, 0.1, 0.1]")).is_some());
    }

    #[test]
    fn the_lower_uav_feels_the_upper_ones_wake_and_the_wind() {
        let s = scenario("[wind]\nmean = [2, 0, 0]\n[vehicle]\ndownwash = true");
        let air = Air::of(&s).unwrap();
        let states: Vec<RigidBodyState> = s.uavs.iter().map(|u| u.initial).collect();
        let hover = s.vehicle.mass * swarm_common::GRAVITY;
        let v = air.velocities(&states, &[hover, hover], 0.0);
        assert_eq!(v[0], Vector3::new(2.0, 0.0, 0.0), "nothing above the upper one");
        let wake = Downwash::new(s.vehicle.disc_area(), 1.225).speed(&states[0].x, hover, &states[1].x);
        assert!(wake > 10.0, "{wake}");
        assert_eq!(v[1], Vector3::new(2.0, 0.0, -wake));
        let idle = air.velocities(&states, &[0.0, hover], 0.0);
        assert_eq!(idle[1], Vector3::new(2.0, 0.0, 0.0), "idle rotors leave no wake");
    }
}
