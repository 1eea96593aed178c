//! Peak resident memory and CPU time of a child process, as the kernel accounts them when
//! the child exits.
//!
//! Sampling `/proc/<pid>/status` while a run goes would both load the machine whose latency
//! is being measured and miss the end of short runs (a one-agent run lasts a fifth of a
//! second). The kernel keeps the exact figures instead, `ru_maxrss`, `ru_utime` and
//! `ru_stime` of the exited child, and Linux's waitid(2) system call returns them without
//! reaping the child (`WNOWAIT`) through a fifth, rusage argument that the C library's
//! wrapper does not expose. The [`Child`] then reaps as usual, so its owner (a
//! [`crate::children::Proc`]) keeps working.

use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

/// What an exited child used.
#[derive(Debug, Clone, Copy)]
pub struct Usage {
    pub status: ExitStatus,
    /// Peak resident memory [MiB].
    pub peak_rss_mib: f64,
    /// CPU time, user and system [s].
    pub cpu_s: f64,
}

/// Waits up to `timeout` for `child` to exit; then its exit status, peak memory and CPU
/// time (`None` on a timeout, the child still running).
pub fn wait_with_usage(child: &mut Child, timeout: Duration) -> Result<Option<Usage>> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(usage) = exited_usage(child.id())? {
            let status = child.wait().context("reaping a child process")?;
            let seconds = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
            return Ok(Some(Usage {
                status,
                peak_rss_mib: usage.ru_maxrss.max(0) as f64 / 1024.0,
                cpu_s: seconds(usage.ru_utime) + seconds(usage.ru_stime),
            }));
        }
        if Instant::now() >= deadline {
            return Ok(None);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The resource usage of the child `pid` once it has exited, leaving it unreaped.
fn exited_usage(pid: u32) -> Result<Option<libc::rusage>> {
    // SAFETY: both out-structures are plain C data, zeroed and written only by the kernel;
    // waitid with WNOHANG does not block and with WNOWAIT changes no process state.
    let (rc, info, usage) = unsafe {
        let mut info: libc::siginfo_t = std::mem::zeroed();
        let mut usage: libc::rusage = std::mem::zeroed();
        let rc = libc::syscall(
            libc::SYS_waitid,
            libc::P_PID,
            pid as libc::id_t,
            &mut info as *mut libc::siginfo_t,
            libc::WEXITED | libc::WNOWAIT | libc::WNOHANG,
            &mut usage as *mut libc::rusage,
        );
        (rc, info, usage)
    };
    if rc != 0 {
        return Err(std::io::Error::last_os_error()).with_context(|| format!("waitid on child {pid}"));
    }
    // With WNOHANG, a child that has not exited leaves the zeroed pid in place.
    // SAFETY: si_pid is valid for the SIGCHLD information waitid fills in.
    let exited = unsafe { info.si_pid() } != 0;
    Ok(exited.then_some(usage))
}

#[cfg(test)]
mod tests {
    use std::process::Command;

    use super::*;

    #[test]
    fn an_exited_child_gives_its_status_peak_memory_and_cpu_time() {
        // A loop of shell built-ins: CPU time of its own, no children to account for.
        let script = "i=0; while [ $i -lt 20000 ]; do i=$((i+1)); done; exit 3";
        let mut child = Command::new("sh").args(["-c", script]).spawn().unwrap();
        let usage = wait_with_usage(&mut child, Duration::from_secs(30)).unwrap().unwrap();
        assert_eq!(usage.status.code(), Some(3));
        assert!(usage.peak_rss_mib > 0.1 && usage.peak_rss_mib < 64.0, "{} MiB", usage.peak_rss_mib);
        assert!(usage.cpu_s > 0.0 && usage.cpu_s < 30.0, "{} s", usage.cpu_s);
    }

    #[test]
    fn a_running_child_times_out_and_stays_waitable() {
        let mut child = Command::new("sleep").arg("10").spawn().unwrap();
        assert!(wait_with_usage(&mut child, Duration::from_millis(50)).unwrap().is_none());
        child.kill().unwrap();
        assert!(!child.wait().unwrap().success());
    }
}
