//! The processes `launch run` starts, and the guarantee that none outlives it.

use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

/// A loopback endpoint on a port that was free a moment ago (the OS picks it).
pub fn free_loopback_endpoint() -> Result<String> {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").context("finding a free port on 127.0.0.1")?;
    Ok(format!("tcp/127.0.0.1:{}", listener.local_addr()?.port()))
}

/// The last lines of a child's log, for an error message.
pub fn log_tail(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| format!("({} unreadable: {e})", path.display()));
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(12)..].join("\n")
}

/// Makes the process `command` starts receive SIGTERM when the thread that starts it ends, as
/// when launch is killed with SIGKILL and has no chance to stop its children itself: they then
/// stop as on a Ctrl-C instead of flying on unattended. Start the command from a thread that
/// outlives the child (the main thread, or one that waits for it).
pub fn stop_with_parent(command: &mut Command) -> &mut Command {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: getpid(2) has no memory effects.
        let parent = unsafe { libc::getpid() };
        // SAFETY: the closure runs between fork and exec and only makes two system calls,
        // prctl(2) and getppid(2), both async-signal-safe; it allocates nothing.
        unsafe {
            command.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The parent may have died before the request took effect. (A raw OS error, not
                // a message: nothing may allocate between fork and exec.)
                if libc::getppid() != parent {
                    return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
                }
                Ok(())
            });
        }
    }
    command
}

/// A started child process with a name for messages. Dropping it stops the process
/// (SIGTERM, then SIGKILL after a grace period) and reaps it.
pub struct Proc {
    pub child: Child,
}

impl Proc {
    /// Starts `exe args…` with stderr sent to `log` (stdout piped when `pipe_stdout`).
    pub fn spawn(name: &str, exe: &Path, args: &[String], log: &Path, pipe_stdout: bool) -> Result<Self> {
        let log_file = File::create(log).with_context(|| format!("creating log file {}", log.display()))?;
        // In a process group of its own, a child does not get the terminal's Ctrl-C: launch
        // stops the world first (it writes its files and tells the agents), then the agents.
        let child = stop_with_parent(&mut Command::new(exe))
            .process_group(0)
            .args(args)
            .stdin(Stdio::null())
            .stdout(if pipe_stdout { Stdio::piped() } else { Stdio::null() })
            .stderr(Stdio::from(log_file))
            .spawn()
            .with_context(|| format!("starting the {name} process ({})", exe.display()))?;
        Ok(Self { child })
    }

    /// Sends SIGTERM (a graceful stop: the world still writes its files).
    pub fn terminate(&self) {
        // SAFETY: kill(2) with a pid we own and a valid signal number has no memory effects.
        unsafe {
            libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM);
        }
    }

    /// Sends SIGKILL (it also ends a stopped process) and reaps it.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// Waits up to `timeout` for the process to exit.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Result<Option<std::process::ExitStatus>> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait()? {
                return Ok(Some(status));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(Some(_)) = self.child.try_wait() {
            return;
        }
        self.terminate();
        if !matches!(self.wait_timeout(Duration::from_secs(3)), Ok(Some(_))) {
            self.kill();
        }
    }
}
