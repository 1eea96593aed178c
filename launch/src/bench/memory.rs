//! Peak resident memory of child processes, from `/proc/<pid>/status`.
//!
//! `VmHWM` is the kernel's own high-water mark of the resident set, so a sample taken at
//! any time holds the peak so far; sampling a few times a second keeps the last reading
//! close to the final peak without loading the machine whose latency is being measured.
//! Once a process has exited (or on a system without `/proc`) nothing more is read and the
//! last reading stands.

/// The largest `VmHWM` seen for each of a set of processes [KiB].
pub struct PeakRss {
    pids: Vec<u32>,
    peak_kib: Vec<u64>,
}

impl PeakRss {
    pub fn new(pids: Vec<u32>) -> Self {
        let peak_kib = vec![0; pids.len()];
        Self { pids, peak_kib }
    }

    pub fn sample(&mut self) {
        for (pid, peak) in self.pids.iter().zip(self.peak_kib.iter_mut()) {
            if let Some(kib) = std::fs::read_to_string(format!("/proc/{pid}/status")).ok().as_deref().and_then(vm_hwm) {
                *peak = (*peak).max(kib);
            }
        }
    }

    /// The peaks in MiB, in the order of the pids given; 0 for a process never read.
    pub fn mib(&self) -> Vec<f64> {
        self.peak_kib.iter().map(|&kib| kib as f64 / 1024.0).collect()
    }
}

/// The `VmHWM:  1234 kB` line of a `/proc/<pid>/status` text [KiB].
fn vm_hwm(status: &str) -> Option<u64> {
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.trim_start_matches("VmHWM:").trim().trim_end_matches("kB").trim().parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_high_water_mark_line() {
        let status = "Name:\tlaunch\nVmPeak:\t  900000 kB\nVmHWM:\t   23456 kB\nVmRSS:\t   20000 kB\n";
        assert_eq!(vm_hwm(status), Some(23456));
        assert_eq!(vm_hwm("Name:\tzombie\n"), None);
    }

    #[test]
    fn samples_this_process() {
        let mut rss = PeakRss::new(vec![std::process::id()]);
        rss.sample();
        let mib = rss.mib()[0];
        assert!(mib > 1.0 && mib < 4096.0, "{mib} MiB");
    }
}
