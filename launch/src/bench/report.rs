//! What `launch bench` prints and writes: a Markdown table (stdout and `bench.md`), every
//! number as JSON (`bench.json`), and a verdict on each of the issue's targets. The targets
//! are reported, never asserted: a busy machine makes a slow run, not a broken build.

use std::fmt::Write;

use serde_json::{json, Value};
use swarm_common::params::SimParams;
use swarm_common::summary::{Percentiles, Summary};

use super::bare::BareRun;
use super::fleet_name;
use super::project::ProjectRun;

/// The project's tick may cost at most this many times the bare loop's (p50 and p99).
pub const MAX_RATIO: f64 = 1.5;
/// Start-up (launch to first tick) of this many agents …
pub const STARTUP_AGENTS: usize = 5;
/// … must take less than this [s].
pub const MAX_STARTUP_S: f64 = 1.0;
/// The paper scenario in lockstep must finish within this wall time after start-up [s].
pub const MAX_PAPER_WALL_S: f64 = 3.0;

/// One fleet size: the project's run and the bare loop beside it.
pub struct Fleet {
    pub agents: usize,
    pub project: ProjectRun,
    pub bare: BareRun,
}

impl Fleet {
    fn ratio(&self) -> Percentiles {
        let (p, b) = (self.project.summary.tick_rtt_us, self.bare.tick_rtt_us);
        Percentiles { p50: p.p50 / b.p50, p99: p.p99 / b.p99 }
    }

    fn ratio_met(&self) -> bool {
        let r = self.ratio();
        r.p50 <= MAX_RATIO && r.p99 <= MAX_RATIO
    }

    /// Simulated seconds per wall second of the project's ticks (start-up excluded).
    fn project_speed(&self) -> f64 {
        let s = &self.project.summary;
        s.sim_time_s / s.wall_time_s
    }

    /// The same for the bare loop, as if each of its ticks were a control tick of the
    /// generated scenario: the speed the bus alone would allow.
    fn bare_speed(&self) -> f64 {
        self.bare.ticks as f64 * SimParams::default().tick_period() / self.bare.wall_s
    }

    /// CPU time of the processes over the ticks they ran [µs].
    fn cpu_per_tick_us(&self) -> CpuPerTick {
        let (project_ticks, bare_ticks) = (self.project.summary.ticks.max(1) as f64, self.bare.ticks.max(1) as f64);
        CpuPerTick {
            world: self.project.world_cpu_s / project_ticks * 1e6,
            agents: self.project.agents_cpu_s / project_ticks * 1e6,
            echoes: self.bare.echoes_cpu_s / bare_ticks * 1e6,
        }
    }

    fn arrived(&self) -> usize {
        self.project.summary.uavs.iter().filter(|u| u.reached).count()
    }
}

/// CPU time per tick [µs]: the world process's, and all agent or echo processes' together.
struct CpuPerTick {
    world: f64,
    agents: f64,
    echoes: f64,
}

fn peak(mib: impl IntoIterator<Item = f64>) -> f64 {
    mib.into_iter().fold(0.0, f64::max)
}

/// (max, mean) of per-process peak memory figures [MiB].
fn max_mean(mib: &[f64]) -> (f64, f64) {
    (peak(mib.iter().copied()), mib.iter().sum::<f64>() / mib.len().max(1) as f64)
}

pub struct Report {
    pub ticks_requested: u64,
    pub observation_bytes: usize,
    pub command_bytes: usize,
    pub fleets: Vec<Fleet>,
    pub paper: Summary,
    /// The zenoh runtime threads the processes ran with, in words.
    pub zenoh_runtime: String,
}

impl Report {
    fn startup(&self) -> Option<f64> {
        self.fleets.iter().find(|f| f.agents == STARTUP_AGENTS).map(|f| f.project.summary.startup_s)
    }

    pub fn markdown(&self) -> String {
        let mut out = String::new();
        let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
        let _ = writeln!(
            out,
            "Lockstep tick round trip [µs] (world publishes every observation → every command back), beside a \
             bare zenoh publish-and-reply loop of the same shape ({} B frames out, {} B back) in the same run; \
             {cpus} CPUs.\n",
            self.observation_bytes, self.command_bytes
        );
        let _ = writeln!(
            out,
            "| agents | ticks | project p50 / p99 | bare p50 / p99 | ratio p50 / p99 | real-time factor project / bare \
             | start-up project / bare [s] | world RSS [MiB] | agent RSS max / mean [MiB] | echo RSS mean [MiB] |"
        );
        let _ = writeln!(out, "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
        for f in &self.fleets {
            let (p, b, r) = (f.project.summary.tick_rtt_us, f.bare.tick_rtt_us, f.ratio());
            let (rss_max, rss_mean) = max_mean(&f.project.agent_rss_mib);
            let (_, echo_mean) = max_mean(&f.bare.echo_rss_mib);
            let s = &f.project.summary;
            let _ = writeln!(
                out,
                "| {} | {} | {:.0} / {:.0} | {:.0} / {:.0} | {:.2} / {:.2} | {:.2} / {:.2} | {:.2} / {:.2} | {:.1} \
                 | {rss_max:.1} / {rss_mean:.1} | {echo_mean:.1} |",
                f.agents,
                s.ticks,
                p.p50,
                p.p99,
                b.p50,
                b.p99,
                r.p50,
                r.p99,
                f.project_speed(),
                f.bare_speed(),
                s.startup_s,
                f.bare.startup_s,
                f.project.world_rss_mib,
            );
        }
        let _ = writeln!(
            out,
            "\nTick round trips in µs. Real-time factor: simulated time over wall time, start-up excluded (the \
             bare loop's ticks counted as {} ms control ticks). Start-up: from launching the processes to the \
             first tick. RSS: peak resident memory of each process.",
            SimParams::default().tick_period() * 1e3
        );
        let ends: Vec<String> = self
            .fleets
            .iter()
            .map(|f| {
                let s = &f.project.summary;
                format!("{}: {}, {} of {} arrived", fleet_name(f.agents), s.status, f.arrived(), f.agents)
            })
            .collect();
        let _ = writeln!(out, "Project runs ended — {}.", ends.join("; "));
        let cpu: Vec<String> = self
            .fleets
            .iter()
            .map(|f| {
                let c = f.cpu_per_tick_us();
                format!(
                    "{}: world {:.0}, agents {:.0} in all ({:.0} each), echo processes {:.0} in all",
                    fleet_name(f.agents),
                    c.world,
                    c.agents,
                    c.agents / f.agents as f64,
                    c.echoes
                )
            })
            .collect();
        let _ = writeln!(out, "CPU time per tick [µs], start-up included — {}.", cpu.join("; "));
        let _ = writeln!(out, "Zenoh runtime threads: {}.", self.zenoh_runtime);
        let p = &self.paper;
        let _ = writeln!(
            out,
            "\nPaper scenario (`launch run`, lockstep, default rates): {}, {} ticks, {:.2} s simulated in {:.2} s wall \
             after a {:.2} s start-up; tick p50 {:.0} µs / p99 {:.0} µs.",
            p.status, p.ticks, p.sim_time_s, p.wall_time_s, p.startup_s, p.tick_rtt_us.p50, p.tick_rtt_us.p99
        );
        let verdict = |met: bool| if met { "met" } else { "missed" };
        let ratios: Vec<String> = self
            .fleets
            .iter()
            .map(|f| {
                let r = f.ratio();
                format!("{} {} ({:.2}× / {:.2}×)", fleet_name(f.agents), verdict(f.ratio_met()), r.p50, r.p99)
            })
            .collect();
        let _ = writeln!(out, "\nTargets:");
        let _ = writeln!(out, "- tick ≤ {MAX_RATIO}× the bare loop, p50 and p99: {}", ratios.join(", "));
        let _ = writeln!(
            out,
            "- start-up of {STARTUP_AGENTS} agents < {MAX_STARTUP_S} s: {}",
            self.startup().map_or("not measured".into(), |s| format!("{} ({s:.2} s)", verdict(s < MAX_STARTUP_S)))
        );
        let _ = writeln!(
            out,
            "- paper scenario wall time < {MAX_PAPER_WALL_S} s: {} ({:.2} s)",
            verdict(p.wall_time_s < MAX_PAPER_WALL_S),
            p.wall_time_s
        );
        out
    }

    pub fn json(&self) -> Value {
        let pct = |p: Percentiles| json!({ "p50": p.p50, "p99": p.p99 });
        let run = |s: &Summary| {
            json!({
                "status": s.status.as_str(),
                "reason": s.reason,
                "ticks": s.ticks,
                "sim_time_s": s.sim_time_s,
                "wall_time_s": s.wall_time_s,
                "startup_s": s.startup_s,
                "tick_rtt_us": pct(s.tick_rtt_us),
                "late_commands": s.late_commands,
            })
        };
        let fleets: Vec<Value> = self
            .fleets
            .iter()
            .map(|f| {
                let rss = |mib: &[f64]| {
                    let (max, mean) = max_mean(mib);
                    json!({ "max": max, "mean": mean, "each": mib })
                };
                let mut project = run(&f.project.summary);
                project["real_time_factor"] = json!(f.project_speed());
                project["arrived"] = json!(f.arrived());
                project["agent_rss_mib"] = rss(&f.project.agent_rss_mib);
                project["world_rss_mib"] = json!(f.project.world_rss_mib);
                project["world_cpu_s"] = json!(f.project.world_cpu_s);
                project["agents_cpu_s"] = json!(f.project.agents_cpu_s);
                json!({
                    "agents": f.agents,
                    "project": project,
                    "bare": {
                        "ticks": f.bare.ticks,
                        "tick_rtt_us": pct(f.bare.tick_rtt_us),
                        "resends": f.bare.resends,
                        "startup_s": f.bare.startup_s,
                        "wall_time_s": f.bare.wall_s,
                        "real_time_factor": f.bare_speed(),
                        "echo_rss_mib": rss(&f.bare.echo_rss_mib),
                        "echoes_cpu_s": f.bare.echoes_cpu_s,
                    },
                    "ratio": pct(f.ratio()),
                    "ratio_met": f.ratio_met(),
                })
            })
            .collect();
        let mut paper = run(&self.paper);
        paper["wall_time_met"] = json!(self.paper.wall_time_s < MAX_PAPER_WALL_S);
        json!({
            "ticks_requested": self.ticks_requested,
            "cpus": std::thread::available_parallelism().map_or(0, |n| n.get()),
            "frame_bytes": { "observation": self.observation_bytes, "command": self.command_bytes },
            "targets": {
                "max_ratio": MAX_RATIO,
                "startup_agents": STARTUP_AGENTS,
                "max_startup_s": MAX_STARTUP_S,
                "max_paper_wall_s": MAX_PAPER_WALL_S,
            },
            "zenoh_runtime": self.zenoh_runtime,
            "fleets": fleets,
            "startup_met": self.startup().map(|s| s < MAX_STARTUP_S),
            "paper": paper,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(p50: f64, p99: f64, startup_s: f64, wall_time_s: f64) -> Summary {
        serde_json::from_value(json!({
            "status": "timeout", "scenario": "bench-5", "seed": 7, "sim_time_s": 20.0,
            "wall_time_s": wall_time_s, "startup_s": startup_s, "ticks": 2000, "collisions": [],
            "min_separation_m": null, "tick_rtt_us": { "p50": p50, "p99": p99 }, "uavs": [],
            "reason": "sim.max_time = 20 s reached", "run_id": "r", "clock": "lockstep",
            "late_commands": 0, "rejected_messages": {},
        }))
        .unwrap()
    }

    fn report(project_p99: f64) -> Report {
        let fleet = Fleet {
            agents: 5,
            project: ProjectRun {
                summary: summary(300.0, project_p99, 0.4, 1.0),
                agent_rss_mib: vec![12.0, 14.0],
                world_rss_mib: 15.0,
                agents_cpu_s: 1.0,
                world_cpu_s: 0.5,
            },
            bare: BareRun {
                ticks: 2000,
                tick_rtt_us: Percentiles { p50: 200.0, p99: 500.0 },
                resends: 0,
                startup_s: 0.3,
                wall_s: 10.0,
                echo_rss_mib: vec![11.0, 13.0],
                echoes_cpu_s: 0.8,
            },
        };
        Report {
            ticks_requested: 2000,
            observation_bytes: 381,
            command_bytes: 73,
            fleets: vec![fleet],
            paper: summary(350.0, 700.0, 0.5, 3.5),
            zenoh_runtime: "zenoh's defaults".into(),
        }
    }

    #[test]
    fn the_table_row_and_the_verdicts_follow_the_numbers() {
        let md = report(750.0).markdown();
        let row = "| 5 | 2000 | 300 / 750 | 200 / 500 | 1.50 / 1.50 | 20.00 / 2.00 | 0.40 / 0.30 | 15.0 | 14.0 / 13.0 | 12.0 |";
        assert!(md.contains(row), "{md}");
        assert!(md.contains("5 agents: timeout, 0 of 5 arrived"), "{md}");
        assert!(md.contains("5 agents: world 250, agents 500 in all (100 each), echo processes 400 in all"), "{md}");
        assert!(md.contains("5 agents met (1.50× / 1.50×)"), "{md}");
        assert!(md.contains("start-up of 5 agents < 1 s: met (0.40 s)"), "{md}");
        assert!(md.contains("paper scenario wall time < 3 s: missed (3.50 s)"), "{md}");
        assert!(report(760.0).markdown().contains("5 agents missed"));
        let json = report(750.0).json();
        assert_eq!(json["fleets"][0]["ratio"]["p99"], 1.5);
        assert_eq!(json["fleets"][0]["project"]["agent_rss_mib"]["max"], 14.0);
        assert_eq!(json["fleets"][0]["project"]["real_time_factor"], 20.0);
        assert_eq!(json["fleets"][0]["bare"]["real_time_factor"], 2.0);
        assert_eq!(json["fleets"][0]["bare"]["echo_rss_mib"]["mean"], 12.0);
        assert_eq!(json["startup_met"], true);
        assert_eq!(json["paper"]["wall_time_met"], false);
    }
}
