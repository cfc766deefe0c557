//! Processes taking turns on one core in short slices (`perf/ab.py`'s `run_sliced`, for
//! the guards `.ci/run` judges). Whatever else loads the machine then loads each of them
//! alike, so the ratio of their rates holds to a percent where their clocks, timed one
//! after the other on a shared host, drift by tens of percent.

use std::io;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::process::{Command, ExitStatus};
use std::time::Duration;

use anyhow::{Context, Result};

/// How long each process runs before the next one's turn (as `perf/ab.py`'s `SLICE`).
pub const SLICE: Duration = Duration::from_millis(20);

/// Runs every command to its end, all pinned to the first core this process may use,
/// one at a time in turns of `slice` (stopped by `SIGSTOP` between turns, so a stopped
/// one uses no CPU time). Returns each one's exit status. On an error every child still
/// running is killed.
pub fn run_sliced(cmds: &mut [Command], slice: Duration) -> Result<Vec<ExitStatus>> {
    let core = pinned_to_first_core()?;
    let mut turns = Turns { pids: Vec::new() };
    for cmd in cmds.iter_mut() {
        // SAFETY: the closure runs in the forked child before exec and only makes the
        // sched_setaffinity system call on a set it owns (async-signal-safe).
        unsafe {
            cmd.pre_exec(move || {
                let rc = libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &core);
                if rc == 0 {
                    Ok(())
                } else {
                    Err(io::Error::last_os_error())
                }
            });
        }
        let child = cmd.spawn().with_context(|| format!("starting {cmd:?}"))?;
        let pid = child.id() as libc::pid_t;
        turns.pids.push(Some(pid));
        signal(pid, libc::SIGSTOP)?;
    }
    let mut statuses = vec![None; cmds.len()];
    while turns.pids.iter().any(Option::is_some) {
        for (k, status) in statuses.iter_mut().enumerate() {
            let Some(pid) = turns.pids[k] else { continue };
            signal(pid, libc::SIGCONT)?;
            std::thread::sleep(slice);
            match reap(pid, libc::WNOHANG)? {
                Some(s) => {
                    *status = Some(s);
                    turns.pids[k] = None;
                }
                None => signal(pid, libc::SIGSTOP)?,
            }
        }
    }
    Ok(statuses.into_iter().flatten().collect())
}

/// The children not yet reaped; dropping it kills and reaps them, so that an error does
/// not leave stopped processes behind.
struct Turns {
    pids: Vec<Option<libc::pid_t>>,
}

impl Drop for Turns {
    fn drop(&mut self) {
        for pid in self.pids.iter().flatten() {
            let _ = signal(*pid, libc::SIGKILL);
            let _ = reap(*pid, 0);
        }
    }
}

/// A set holding only the lowest-numbered CPU of this process's own affinity mask.
fn pinned_to_first_core() -> Result<libc::cpu_set_t> {
    // SAFETY: the sets are plain bit arrays we own; the calls only read or write them.
    unsafe {
        let mut allowed: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut allowed) != 0 {
            return Err(io::Error::last_os_error()).context("reading this process's CPUs");
        }
        let first = (0..libc::CPU_SETSIZE as usize)
            .find(|&c| libc::CPU_ISSET(c, &allowed))
            .context("this process may run on no CPU")?;
        let mut one: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(first, &mut one);
        Ok(one)
    }
}

fn signal(pid: libc::pid_t, sig: libc::c_int) -> Result<()> {
    // SAFETY: kill takes plain integers; `pid` is our own child, not yet reaped.
    if unsafe { libc::kill(pid, sig) } == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error()).with_context(|| format!("signal {sig} to {pid}"))
    }
}

/// The child's exit status once it has ended; `None` while it runs (with `WNOHANG`).
fn reap(pid: libc::pid_t, flags: libc::c_int) -> Result<Option<ExitStatus>> {
    let mut status = 0;
    // SAFETY: waitpid writes the status into the integer we own.
    match unsafe { libc::waitpid(pid, &mut status, flags) } {
        0 => Ok(None),
        p if p == pid => Ok(Some(ExitStatus::from_raw(status))),
        _ => Err(io::Error::last_os_error()).with_context(|| format!("waiting for {pid}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(script: &str) -> Command {
        let mut c = Command::new("sh");
        c.args(["-c", script]);
        c
    }

    #[test]
    fn each_command_ends_with_its_own_status() {
        let mut cmds = [sh("exit 0"), sh("sleep 0.1; exit 3"), sh("exit 5")];
        let codes: Vec<_> = run_sliced(&mut cmds, Duration::from_millis(5))
            .unwrap()
            .iter()
            .map(|s| s.code())
            .collect();
        assert_eq!(codes, [Some(0), Some(3), Some(5)]);
    }

    #[test]
    fn the_commands_share_one_core() {
        let dir = std::env::temp_dir().join(format!("panflow-sliced-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut cmds: Vec<_> = (0..2)
            .map(|k| {
                sh(&format!(
                    "grep Cpus_allowed_list /proc/self/status > {}/{k}",
                    dir.display()
                ))
            })
            .collect();
        let ok = run_sliced(&mut cmds, Duration::from_millis(5)).unwrap();
        assert!(ok.iter().all(|s| s.success()));
        let seen: Vec<String> = (0..2)
            .map(|k| std::fs::read_to_string(dir.join(k.to_string())).unwrap())
            .collect();
        std::fs::remove_dir_all(&dir).unwrap();
        let cpus = seen[0].split(':').nth(1).unwrap().trim().to_string();
        assert!(
            cpus.parse::<usize>().is_ok(),
            "one core, not a range: {cpus}"
        );
        assert_eq!(seen[0], seen[1]);
    }

    #[test]
    fn a_command_that_cannot_start_is_an_error() {
        let mut cmds = [sh("sleep 30"), Command::new("/no/such/program")];
        let t = std::time::Instant::now();
        assert!(run_sliced(&mut cmds, Duration::from_millis(5)).is_err());
        // The first was killed, not waited for.
        assert!(t.elapsed() < Duration::from_secs(10));
    }
}
