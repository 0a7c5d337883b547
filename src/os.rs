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

/// Lowers the calling thread's priority to niceness `nice` (Linux: per thread). Raising
/// niceness needs no privileges; a failure is logged, never fatal.
pub fn set_thread_nice(nice: i32) {
    if nice == 0 {
        return;
    }
    #[cfg(target_os = "linux")]
    {
        // SAFETY: setpriority takes plain integers and touches no memory of ours.
        let r = unsafe { libc::setpriority(libc::PRIO_PROCESS, current_tid(), nice) };
        if r != 0 {
            tracing::warn!(
                "planner.nice = {nice}: setpriority failed ({}); rollouts keep nice 0",
                std::io::Error::last_os_error()
            );
        }
    }
}

/// Puts the calling thread on SCHED_FIFO at `priority` (Linux); a refusal (no privilege) is
/// logged and the thread stays on the normal scheduler.
pub fn set_realtime_priority(priority: i32) {
    if priority <= 0 {
        return;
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
        if r == 0 {
            tracing::info!("plant thread on SCHED_FIFO priority {priority}");
        } else {
            tracing::warn!(
                "plant.rt_priority = {priority}: SCHED_FIFO refused ({}); the plant thread \
                 runs on the normal scheduler (grant CAP_SYS_NICE or an rtprio limit, or set \
                 planner.nice = 10 so the rollouts yield to it)",
                std::io::Error::from_raw_os_error(r)
            );
        }
    }
}

#[cfg(test)]
mod tests {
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
}
