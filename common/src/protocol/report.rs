//! The lines a world started with `--progress` prints on stdout, one JSON object a line,
//! for the program that started it (`launch run`, the tests): where it listens and how far
//! the run has got. This module owns the format: the world writes with [`WorldReport::line`]
//! and readers parse with [`WorldReport::parse`]; a golden test pins each line's text.

use serde::{Deserialize, Serialize};

/// One line of the world's `--progress` output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum WorldReport {
    /// The world's session is open and listens on these zenoh locators (the real port when
    /// it was asked to listen on port 0). Printed once, before any agent is admitted.
    Listening { endpoints: Vec<String> },
    /// Every UAV has a live agent; the clock starts now.
    ClockStarted { uavs: u32 },
    /// The live view (Foxglove WebSocket) listens at this URL, with its real port.
    LiveView { url: String },
    /// How far the run has got, at most a few times a second.
    Progress { sim_time_s: f64, max_time_s: f64, arrived: u32, uavs: u32 },
}

impl WorldReport {
    /// The JSON line (without its newline).
    pub fn line(&self) -> String {
        serde_json::to_string(self).expect("a report serialises")
    }

    /// Parses one line; `None` for anything else a world might print.
    pub fn parse(line: &str) -> Option<Self> {
        serde_json::from_str(line.trim()).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_round_trip_through_their_stable_lines() {
        let listening = WorldReport::Listening { endpoints: vec!["tcp/127.0.0.1:40123".into()] };
        assert_eq!(listening.line(), r#"{"listening":{"endpoints":["tcp/127.0.0.1:40123"]}}"#);
        let started = WorldReport::ClockStarted { uavs: 5 };
        assert_eq!(started.line(), r#"{"clock_started":{"uavs":5}}"#);
        let progress = WorldReport::Progress { sim_time_s: 1.5, max_time_s: 600.0, arrived: 2, uavs: 5 };
        assert_eq!(progress.line(), r#"{"progress":{"sim_time_s":1.5,"max_time_s":600.0,"arrived":2,"uavs":5}}"#);
        let live = WorldReport::LiveView { url: "ws://127.0.0.1:8765".into() };
        assert_eq!(live.line(), r#"{"live_view":{"url":"ws://127.0.0.1:8765"}}"#);
        for report in [listening, started, live, progress] {
            assert_eq!(WorldReport::parse(&report.line()), Some(report));
        }
        assert_eq!(WorldReport::parse("2026-01-01 INFO something"), None);
        assert_eq!(WorldReport::parse(r#"{"progress":{"sim_time_s":1}}"#), None, "a line missing keys is not a report");
    }
}
