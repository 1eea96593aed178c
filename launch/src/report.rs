//! The readable summary `launch run` prints.

use std::fmt::Write;

use swarm_common::summary::Summary;

pub fn render(s: &Summary, launch_wall_s: f64) -> String {
    let mut out = String::new();
    let rtf = if s.wall_time_s > 0.0 { s.sim_time_s / s.wall_time_s } else { 0.0 };
    let _ = writeln!(out, "\n{} — {}: {}", s.scenario, s.status, s.reason);
    let asked = s.requested_speed.map_or(String::new(), |k| format!(" of {k}× asked"));
    let _ = writeln!(
        out,
        "sim {:.2} s in {:.2} s wall ({rtf:.1}× real time{asked}, {}), startup {:.2} s, launch total {launch_wall_s:.2} s",
        s.sim_time_s, s.wall_time_s, s.clock, s.startup_s
    );
    if s.clock_wait_s > 0.0 {
        let _ = writeln!(out, "the clock waited {:.2} s in all for agents more than one tick behind", s.clock_wait_s);
    }
    for f in &s.faults {
        let _ = writeln!(out, "  fault: UAV {} {} at t = {:.2} s: {}", f.uav, f.event, f.time_s, f.detail);
    }
    let _ = writeln!(
        out,
        "{} ticks, tick round trip p50 {:.0} µs / p99 {:.0} µs, late commands {}, min separation {}, collisions {}",
        s.ticks,
        s.tick_rtt_us.p50,
        s.tick_rtt_us.p99,
        s.late_commands,
        s.min_separation_m.map_or("n/a".into(), |d| format!("{d:.2} m")),
        s.collisions.len()
    );
    for c in &s.collisions {
        let _ = writeln!(
            out,
            "  collision: {} at t = {:.3} s, UAVs {:?}, distance {:.3} m",
            c.kind, c.time_s, c.uavs, c.distance_m
        );
    }
    if !s.rejected_messages.is_empty() {
        let counts: Vec<String> = s.rejected_messages.iter().map(|(reason, n)| format!("{reason} {n}")).collect();
        let _ = writeln!(out, "rejected messages: {}", counts.join(", "));
    }
    let _ = writeln!(out, "\n  UAV  reached  arrival [s]  moves  waits  temp goals  start → goal");
    for u in &s.uavs {
        let _ = writeln!(
            out,
            "  {:>3}  {:<7}  {:>11}  {:>5}  {:>5}  {:>10}  {} → {}{}",
            u.id,
            if u.reached { "yes" } else { "no" },
            u.arrival_time_s.map_or("-".into(), |t| format!("{t:.2}")),
            u.moves,
            u.waits,
            u.temporary_goals,
            u.start,
            u.goal,
            u.stuck.as_ref().map_or(String::new(), |r| format!("  (stuck: {r:?})"))
        );
    }
    out
}
