//! Peak resident memory of a child process, as the kernel accounts it when the child exits.
//!
//! Sampling `/proc/<pid>/status` while a run goes would both load the machine whose latency
//! is being measured and miss the end of short runs (a one-agent run lasts a fifth of a
//! second). The kernel keeps the exact figure instead, `ru_maxrss` of the exited child, and
//! Linux's waitid(2) system call returns it without reaping the child (`WNOWAIT`) through a
//! fifth, rusage argument that the C library's wrapper does not expose. The [`Child`] then
//! reaps as usual, so its owner (a [`crate::children::Proc`]) keeps working.

use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

/// Waits up to `timeout` for `child` to exit; then its exit status and peak resident
/// memory [MiB] (`None` on a timeout, the child still running).
pub fn wait_with_peak_rss(child: &mut Child, timeout: Duration) -> Result<Option<(ExitStatus, f64)>> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(kib) = exited_peak_rss_kib(child.id())? {
            let status = child.wait().context("reaping a child process")?;
            return Ok(Some((status, kib as f64 / 1024.0)));
        }
        if Instant::now() >= deadline {
            return Ok(None);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// `ru_maxrss` [KiB] of the child `pid` once it has exited, leaving it unreaped.
fn exited_peak_rss_kib(pid: u32) -> Result<Option<u64>> {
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
    Ok(exited.then_some(usage.ru_maxrss.max(0) as u64))
}

#[cfg(test)]
mod tests {
    use std::process::Command;

    use super::*;

    #[test]
    fn an_exited_child_gives_its_status_and_peak_memory() {
        let mut child = Command::new("sh").args(["-c", "exit 3"]).spawn().unwrap();
        let (status, mib) = wait_with_peak_rss(&mut child, Duration::from_secs(10)).unwrap().unwrap();
        assert_eq!(status.code(), Some(3));
        assert!(mib > 0.1 && mib < 64.0, "{mib} MiB");
    }

    #[test]
    fn a_running_child_times_out_and_stays_waitable() {
        let mut child = Command::new("sleep").arg("10").spawn().unwrap();
        assert!(wait_with_peak_rss(&mut child, Duration::from_millis(50)).unwrap().is_none());
        child.kill().unwrap();
        assert!(!child.wait().unwrap().success());
    }
}
