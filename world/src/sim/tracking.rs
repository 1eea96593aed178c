//! How closely each UAV flies its agent's reference (`summary.json` `uavs[].tracking_error_m`):
//! the distance from its true position to its command's set-point, sampled once per command
//! as the world takes it, against the state of the tick the command answers (the state its
//! agent saw). A command older than the tick before is not sampled: the world no longer keeps
//! that state.

use nalgebra::Vector3;
use swarm_common::protocol::Command;
use swarm_common::summary::TrackingError;

use super::histogram::LogHistogram;
use super::WorldSim;

impl WorldSim {
    /// Samples the tracking error of `command`'s UAV, which the world has just taken.
    pub(super) fn sample_tracking(&mut self, command: &Command) {
        let i = command.id as usize;
        let seen = if command.tick == self.tick {
            Some(self.fleet.states()[i].x)
        } else if command.tick + 1 == self.tick {
            self.previous_positions.get(i).copied()
        } else {
            None
        };
        if let Some(x) = seen {
            self.books[i].tracking.record((x - Vector3::from(command.setpoint)).norm());
        }
    }
}

/// The percentiles of `samples`; `None` without samples.
pub(super) fn summary(samples: &LogHistogram) -> Option<TrackingError> {
    Some(TrackingError { p50: samples.quantile(0.50)?, p99: samples.quantile(0.99)?, max: samples.max()? })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::fixture::{command, fly_to, holding, scenario};
    use swarm_common::controller::Controller;
    use swarm_common::intent::Intent;
    use swarm_common::summary::Percentiles;

    const ONE_UAV: &str = "[room]\nsize = [3, 3, 3]\n[[uav]]\nstart = [1, 1, 1]\ngoal = [2, 1, 1]\n";

    /// Within a histogram bin above `exact`.
    fn near(got: f64, exact: f64) -> bool {
        got >= exact - 1e-12 && got <= exact * (1.0 + 1.0 / 128.0) + 1e-12
    }

    #[test]
    fn a_known_sequence_of_set_points_around_a_hovering_uav() {
        let s = scenario(ONE_UAV);
        let centre = s.room.centre(s.uavs[0].start);
        let mut sim = WorldSim::new(&s);
        // Hovering in place, with set-points 1, 2, …, 100 cm away, in a scrambled order.
        for i in 0..100u32 {
            let off = f64::from((i * 37) % 100 + 1) / 100.0;
            let c = command(&sim, sim.hover_thrust, centre + Vector3::new(0.0, off, 0.0), holding(s.uavs[0].start));
            sim.set_command(c).unwrap();
            sim.advance();
        }
        assert!((sim.states()[0].x - centre).norm() < 1e-12, "it stayed put");
        let t = sim.uav_summaries()[0].tracking_error_m.unwrap();
        assert!(near(t.p50, 0.50) && near(t.p99, 0.99), "{t:?}");
        assert!((t.max - 1.0).abs() < 1e-12, "{t:?}");
    }

    #[test]
    fn the_tracking_error_is_the_distance_in_the_trajectory_rows() {
        let s = scenario(ONE_UAV);
        let (start, goal) = (s.uavs[0].start, s.uavs[0].goal);
        let controller = Controller::new(&s.vehicle, &s.controller);
        let mut sim = WorldSim::new(&s);
        assert_eq!(sim.uav_summaries()[0].tracking_error_m, None, "no command yet");
        let moving = Intent { target: Some(goal), ..holding(start) };
        let mut rows = Vec::new();
        for _ in 0..400 {
            sim.set_command(fly_to(&sim, &controller, s.room.centre(goal), moving)).unwrap();
            rows.extend(sim.advance());
        }
        // Each tick's row: the state the command answered and the command's set-point.
        let mut errors: Vec<f64> = rows.iter().map(|r| (r.state.x - r.setpoint).norm()).collect();
        let max = errors.iter().copied().fold(0.0, f64::max);
        let exact = Percentiles::of(&mut errors);
        let t = sim.uav_summaries()[0].tracking_error_m.unwrap();
        assert!(near(t.p50, exact.p50) && near(t.p99, exact.p99), "{t:?} for {exact:?}");
        assert_eq!(t.max, max);
        assert!(t.max > 0.99 && t.p50 < t.p99, "a one-cell step: {t:?}");
    }

    #[test]
    fn a_late_command_is_sampled_against_the_state_its_agent_saw() {
        let s = scenario(ONE_UAV);
        let mut sim = WorldSim::new(&s);
        let held = holding(s.uavs[0].start);
        // Falling (no thrust): each tick's state differs from the one before.
        let at_zero = sim.states()[0].x;
        sim.set_command(command(&sim, 0.0, at_zero, held)).unwrap();
        sim.advance();
        let at_one = sim.states()[0].x;
        sim.advance();
        assert!((sim.states()[0].x - at_one).norm() > 1e-4);
        // A tick late: against the state of tick 1, which it answers.
        sim.set_command(Command { tick: 1, ..command(&sim, 0.0, at_one, held) }).unwrap();
        // Two ticks late: that state is gone, so it is not sampled.
        sim.set_command(Command { tick: 0, ..command(&sim, 0.0, at_zero + Vector3::x(), held) }).unwrap();
        let t = sim.uav_summaries()[0].tracking_error_m.unwrap();
        assert_eq!((t.p50, t.p99, t.max), (0.0, 0.0, 0.0));
    }
}
