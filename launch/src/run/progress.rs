//! The progress both engines show while a run goes: a bar on an interactive terminal, a
//! plain line every few seconds otherwise.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// How often a plain progress line goes out when stderr is not a terminal.
const PLAIN_EVERY: Duration = Duration::from_secs(5);

pub(super) struct Progress {
    bar: Option<ProgressBar>,
    plain: bool,
    last_line: Mutex<Instant>,
}

impl Progress {
    pub(super) fn new(enabled: bool, max_time: f64) -> Self {
        let interactive = enabled && std::io::stderr().is_terminal();
        let bar = interactive.then(|| {
            let bar = ProgressBar::new((max_time * 10.0) as u64);
            bar.set_style(
                ProgressStyle::with_template("{spinner} sim {msg} [{elapsed_precise}]")
                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
            );
            bar
        });
        Self { bar, plain: enabled && !interactive, last_line: Mutex::new(Instant::now()) }
    }

    pub(super) fn update(&self, t: f64, arrived: u32, uavs: u32) {
        let msg = format!("{t:.1} s, {arrived}/{uavs} UAVs arrived");
        if let Some(bar) = &self.bar {
            bar.set_position((t * 10.0) as u64);
            bar.set_message(msg);
            bar.tick();
        } else if self.plain {
            let mut last = self.last_line.lock().expect("progress lock");
            if last.elapsed() > PLAIN_EVERY {
                *last = Instant::now();
                eprintln!("progress: {msg}");
            }
        }
    }

    pub(super) fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// What a run tells the user of its live view.
pub(super) fn live_view(url: &str) {
    eprintln!("live view on {url}: in Foxglove, open a connection → Foxglove WebSocket → {url}")
}
