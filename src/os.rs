//! Per-thread scheduling on the host OS: the thread id, niceness, and SCHED_FIFO. With
//! `src/mujoco/`, the only place with `unsafe`. Every call is best effort: a refusal is
//! logged, never fatal.

/// The calling thread's kernel id (priorities are per thread on Linux).
#[cfg(target_os = "linux")]
pub fn current_tid() -> libc::id_t {
    // SAFETY: gettid takes no arguments and cannot fail.
    unsafe { libc::syscall(libc::SYS_gettid) as libc::id_t }
}

/// The calling thread's niceness (Linux).
#[cfg(target_os = "linux")]
pub fn thread_nice() -> i32 {
    // SAFETY: getpriority takes plain integers and touches no memory of ours.
    unsafe { libc::getpriority(libc::PRIO_PROCESS, current_tid()) }
}

/// The calling thread's scheduling policy (`libc::SCHED_OTHER`, `SCHED_FIFO`, ...).
#[cfg(target_os = "linux")]
pub fn thread_policy() -> i32 {
    // SAFETY: sched_getscheduler takes a thread id and touches no memory of ours.
    unsafe { libc::sched_getscheduler(current_tid() as libc::pid_t) }
}

/// The process's autogroup: its niceness to read (`/autogroup-716 nice 0`) and write.
#[cfg(target_os = "linux")]
const AUTOGROUP: &str = "/proc/self/autogroup";

/// Lowers the niceness of the process's autogroup to `nice` (Linux with
/// `kernel.sched_autogroup_enabled`): there a thread's niceness only ranks it within its
/// session's group, and the groups share the CPUs evenly, so a planner at nice −10 would
/// still get only half of a machine shared with another session's program. Needs
/// CAP_SYS_NICE; without autogroups or the privilege, a debug or warning line and nothing
/// else.
pub fn set_autogroup_nice(nice: i32) {
    #[cfg(target_os = "linux")]
    {
        if autogroup_nice().is_none() {
            // No file without autogroups; an empty one where the process sits in a
            // cgroup of its own (a container), which the autogroup does not rank.
            tracing::debug!("{AUTOGROUP}: the process is in no autogroup to lower");
            return;
        }
        if let Err(e) = std::fs::write(AUTOGROUP, nice.to_string()) {
            tracing::warn!(
                "planner.nice = {nice}: lowering the session's autogroup failed ({e}); \
                 other sessions' programs keep an even share of the CPUs"
            );
        }
    }
}

/// The niceness of the process's autogroup, read from `/proc/self/autogroup`
/// (`/autogroup-716 nice 0`): `None` without autogroups, and where the file is empty
/// because the process belongs to another task group (a container's cgroup).
pub fn autogroup_nice() -> Option<i32> {
    #[cfg(target_os = "linux")]
    {
        parse_autogroup(&std::fs::read_to_string(AUTOGROUP).ok()?)
    }
    #[cfg(not(target_os = "linux"))]
    None
}

/// The niceness in the text of `/proc/<pid>/autogroup`; `None` for any other text.
fn parse_autogroup(text: &str) -> Option<i32> {
    let (_, nice) = text.trim().rsplit_once(" nice ")?;
    nice.parse().ok()
}

/// Puts the calling thread on the normal scheduler at niceness `nice`: it leaves SCHED_FIFO
/// if it inherited it (threads inherit their creator's policy, and the daemon's service
/// threads run on SCHED_FIFO, see [`set_realtime_priority`]). Raising niceness needs no
/// privileges, lowering it below 0 CAP_SYS_NICE; a failure is logged, never fatal.
pub fn set_thread_nice(nice: i32) {
    #[cfg(target_os = "linux")]
    {
        if thread_policy() != libc::SCHED_OTHER {
            let param = libc::sched_param { sched_priority: 0 };
            // SAFETY: `param` is a valid sched_param that outlives the call; pthread_self
            // is the calling thread.
            let r = unsafe {
                libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_OTHER, &param)
            };
            if r != 0 {
                tracing::warn!(
                    "leaving SCHED_FIFO failed ({})",
                    std::io::Error::from_raw_os_error(r)
                );
            }
        }
        if nice == 0 || thread_nice() == nice {
            return;
        }
        // SAFETY: setpriority takes plain integers and touches no memory of ours.
        let r = unsafe { libc::setpriority(libc::PRIO_PROCESS, current_tid(), nice) };
        if r != 0 {
            tracing::warn!(
                "planner.nice = {nice}: setpriority failed ({}); rollouts keep nice 0 \
                 (a negative niceness needs CAP_SYS_NICE or a nice limit, see `ulimit -e`)",
                std::io::Error::last_os_error()
            );
        }
    }
}

/// Puts the calling thread on SCHED_FIFO at `priority` (Linux), or on the normal scheduler
/// when `priority` is 0. `key` is the configuration key that asked for it, for the log. A
/// refusal (no privilege) is logged and the thread stays on the normal scheduler.
pub fn set_realtime_priority(priority: i32, key: &str) {
    match try_realtime_priority(priority) {
        Ok(()) if priority > 0 => tracing::info!("{key} = {priority}: thread on SCHED_FIFO"),
        Ok(()) => {}
        Err(e) => tracing::warn!(
            "{key} = {priority}: SCHED_FIFO refused ({e}); the thread runs on the normal \
             scheduler (grant CAP_SYS_NICE or an rtprio limit, or set planner.nice = 10 so \
             the rollouts yield to it)"
        ),
    }
}

/// [`set_realtime_priority`] without the log: the refusal, if any.
pub fn try_realtime_priority(priority: i32) -> std::io::Result<()> {
    if priority <= 0 {
        set_thread_nice(0);
        return Ok(());
    }
    #[cfg(target_os = "linux")]
    {
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: `param` is a valid sched_param that outlives the call; pthread_self is
        // the calling thread.
        let r =
            unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
        if r != 0 {
            return Err(std::io::Error::from_raw_os_error(r));
        }
    }
    Ok(())
}

/// Locks the process's pages in memory, present and future (`mlockall`), so that the 500 Hz
/// plant thread never waits on a page fault (nor on the address-space lock a fault takes,
/// which other threads' `mmap`/`munmap` hold). Only as root (CAP_IPC_LOCK, not held to the
/// limit) or under an unlimited memory-lock limit: under a finite one a later allocation
/// past it would fail, so it is refused with that reason instead.
pub fn lock_memory() -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: `lim` is a valid rlimit the call writes.
        if unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut lim) } != 0 {
            return Err(std::io::Error::last_os_error());
        }
        // SAFETY: geteuid has no preconditions.
        let root = unsafe { libc::geteuid() } == 0;
        // Root (CAP_IPC_LOCK) is not held to the limit.
        if lim.rlim_cur != libc::RLIM_INFINITY && !root {
            return Err(std::io::Error::other(format!(
                "the memory-lock limit is {} bytes, not unlimited",
                lim.rlim_cur
            )));
        }
        // SAFETY: plain system call on the calling process; no memory is passed.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    /// Whether this process may lower a niceness to `nice` (< 0): CAP_SYS_NICE in its
    /// effective set, or an RLIMIT_NICE that allows it (down to 20 − rlim_cur), as the
    /// kernel's `can_nice` decides.
    #[cfg(target_os = "linux")]
    fn may_lower_nice_to(nice: i32) -> bool {
        let status = std::fs::read_to_string("/proc/self/status").unwrap();
        let cap_eff = status
            .lines()
            .find_map(|l| l.strip_prefix("CapEff:"))
            .map(|h| u64::from_str_radix(h.trim(), 16).unwrap())
            .unwrap();
        const CAP_SYS_NICE: u32 = 23;
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: `lim` is a valid rlimit the call writes.
        assert_eq!(unsafe { libc::getrlimit(libc::RLIMIT_NICE, &mut lim) }, 0);
        cap_eff >> CAP_SYS_NICE & 1 == 1 || lim.rlim_cur as i64 >= 20 - nice as i64
    }

    /// The niceness applies to the calling thread only, not to the process.
    #[cfg(target_os = "linux")]
    #[test]
    fn set_thread_nice_lowers_only_the_calling_thread() {
        let before = super::thread_nice();
        let inside = std::thread::spawn(move || {
            super::set_thread_nice(before + 7);
            super::thread_nice()
        })
        .join()
        .unwrap();
        assert_eq!(inside, before + 7);
        assert_eq!(super::thread_nice(), before);
    }

    /// A thread that inherits SCHED_FIFO from its creator leaves it when it asks for the
    /// normal scheduler, as the planner and rollout threads do under the daemon's service
    /// threads. Where SCHED_FIFO is refused (no privilege) there is nothing to test: the
    /// test says it skipped.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_thread_created_under_fifo_returns_to_the_normal_scheduler() {
        let (parent, child, after) = std::thread::spawn(|| {
            super::set_realtime_priority(5, "test");
            let parent = super::thread_policy();
            let (child, after) = std::thread::spawn(|| {
                let inherited = super::thread_policy();
                super::set_thread_nice(0);
                (inherited, super::thread_policy())
            })
            .join()
            .unwrap();
            (parent, child, after)
        })
        .join()
        .unwrap();
        if parent != libc::SCHED_FIFO {
            // Nothing to test without the privilege: say so rather than pass silently. Written
            // to the process's stderr itself, past the harness's capture (which hides what a
            // passing test prints through `eprintln!`), so the CI log shows the skip.
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "os::tests: skipped: SCHED_FIFO refused (no privilege)"
            );
            return;
        }
        assert_eq!(child, parent, "a new thread inherits its creator's policy");
        assert_eq!(after, libc::SCHED_OTHER);
    }

    /// A negative niceness (`planner.nice < 0`) is taken where the thread may lower it
    /// (CAP_SYS_NICE in its effective set, or an RLIMIT_NICE that allows it) and refused
    /// otherwise, the thread left as it was; either way only the calling thread changes.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_negative_niceness_is_taken_with_the_privilege_and_refused_without() {
        let before = super::thread_nice();
        let inside = std::thread::spawn(|| {
            super::set_thread_nice(-3);
            super::thread_nice()
        })
        .join()
        .unwrap();
        let may = may_lower_nice_to(-3);
        assert_eq!(inside, if may { -3 } else { before }, "may lower: {may}");
        assert_eq!(super::thread_nice(), before);
    }

    /// The autogroup file's niceness, and no niceness from an empty file (a process in a
    /// container's cgroup, which failed CI at stop 47) or any other text.
    #[test]
    fn the_autogroup_text_gives_its_niceness_or_none() {
        assert_eq!(super::parse_autogroup("/autogroup-716 nice 0\n"), Some(0));
        assert_eq!(super::parse_autogroup("/autogroup-3 nice -10\n"), Some(-10));
        assert_eq!(super::parse_autogroup(""), None);
        assert_eq!(super::parse_autogroup("/autogroup-3 nice \n"), None);
        assert_eq!(super::parse_autogroup("/autogroup-3\n"), None);
    }

    /// The session's autogroup takes a lower niceness where the privilege allows it (read
    /// back from `/proc/self/autogroup`), and is restored after.
    #[cfg(target_os = "linux")]
    #[test]
    fn the_autogroup_takes_a_negative_niceness_with_the_privilege() {
        let Some(before) = super::autogroup_nice() else {
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "os::tests: skipped: the process is in no autogroup"
            );
            return;
        };
        super::set_autogroup_nice(-1);
        let after = super::autogroup_nice().expect("the autogroup is still readable");
        if may_lower_nice_to(-1) && before != -1 {
            assert_eq!(after, -1);
        }
        super::set_autogroup_nice(before);
        assert_eq!(super::autogroup_nice(), Some(before));
    }
}
