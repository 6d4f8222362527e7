//! Real-time scheduling for the wall-clock delivery thread.
//!
//! Under the default policy (SCHED_OTHER) a thread that wakes for a due delivery competes with
//! every other runnable thread of the machine (in a local run, the peers' own processes) and with
//! the kernel's timer slack (50 us by default): on a loaded 2-core machine that put the 99th
//! percentile of netem's delivered-delay error near 0.5 ms. Under SCHED_FIFO the thread preempts
//! every normal thread when it wakes and its timers get no slack. This needs CAP_SYS_NICE (root,
//! or an RLIMIT_RTPRIO above zero); without it the thread keeps the normal policy and the caller
//! reports why. The kernel's real-time throttling (sched_rt_runtime_us, 95 % of each second by
//! default) still leaves other threads the rest of a core should the thread spin too long.

/// Puts the calling thread under SCHED_FIFO at `priority` (1..=99).
#[cfg(target_os = "linux")]
pub fn make_current_thread_fifo(priority: i32) -> std::io::Result<()> {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: `param` is a valid sched_param for the duration of the call; pid 0 is the calling
    // thread, and sched_setscheduler reads nothing else.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 { Ok(()) } else { Err(std::io::Error::last_os_error()) }
}

#[cfg(not(target_os = "linux"))]
pub fn make_current_thread_fifo(_priority: i32) -> std::io::Result<()> {
    Err(std::io::Error::new(std::io::ErrorKind::Unsupported, "SCHED_FIFO is only requested on Linux"))
}

/// Lowers the nice value of the calling thread, and so of every thread it creates afterwards, to
/// `nice` (-20..=19): in wall time netem does this before it starts its runtime, so that Zenoh's
/// own threads, which the delivery thread's publications go through, are not starved by a busy
/// machine either. Needs CAP_SYS_NICE for a negative value.
#[cfg(target_os = "linux")]
pub fn renice_current_thread(nice: i32) -> std::io::Result<()> {
    // SAFETY: setpriority takes plain integers; who = 0 with PRIO_PROCESS is the calling thread
    // on Linux (nice values are per thread there).
    let rc = unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, nice) };
    if rc == 0 { Ok(()) } else { Err(std::io::Error::last_os_error()) }
}

#[cfg(not(target_os = "linux"))]
pub fn renice_current_thread(_nice: i32) -> std::io::Result<()> {
    Err(std::io::Error::new(std::io::ErrorKind::Unsupported, "renice is only requested on Linux"))
}
