//! The operating system's side of real time: the monotonic clock, sleeping to
//! an absolute deadline, SCHED_FIFO, locked memory, timer slack.

/// Nanoseconds on CLOCK_MONOTONIC.
pub(crate) fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (ts.tv_sec as u64)
        .wrapping_mul(1_000_000_000)
        .wrapping_add(ts.tv_nsec as u64)
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (returns at once if it has).
#[cfg(target_os = "linux")]
pub(crate) fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let r = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if r != libc::EINTR {
            return;
        }
    }
}

#[cfg(not(target_os = "linux"))]
pub(crate) fn sleep_until_ns(deadline_ns: u64) {
    let now = now_ns();
    if deadline_ns > now {
        std::thread::sleep(std::time::Duration::from_nanos(deadline_ns - now));
    }
}

/// Makes the calling thread as real-time as the system allows: SCHED_FIFO at
/// `fifo_priority` (0 leaves the scheduler alone), memory locked, the timer
/// slack at 1 ns. Returns one warning per thing the system refused; never fails.
pub(crate) fn make_realtime(fifo_priority: i32, lock_memory: bool) -> Vec<String> {
    let mut warnings = Vec::new();
    if fifo_priority > 0
        && let Err(e) = set_fifo(fifo_priority)
    {
        warnings.push(format!(
            "SCHED_FIFO at priority {fifo_priority} refused ({e}): the loop runs at normal priority and may miss deadlines under load"
        ));
    }
    if lock_memory && let Some(w) = lock_all_memory() {
        warnings.push(w);
    }
    set_timer_slack();
    warnings
}

pub(crate) fn set_fifo(priority: i32) -> Result<(), std::io::Error> {
    // SAFETY: sched_get_priority_max takes a policy constant and has no other effect.
    let max = unsafe { libc::sched_get_priority_max(libc::SCHED_FIFO) };
    let param = libc::sched_param {
        sched_priority: priority.clamp(1, max.max(1)),
    };
    // SAFETY: pthread_self is the calling thread; `param` is a valid sched_param.
    let r = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::from_raw_os_error(r))
    }
}

/// Locks current and future memory only where that cannot make later
/// allocations fail: with an unlimited RLIMIT_MEMLOCK (root, or a raised
/// limit). Under a finite limit, locking the future would turn the limit into
/// an out-of-memory abort; the current pages are locked if they fit.
fn lock_all_memory() -> Option<String> {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `lim` is a valid, writable rlimit.
    let unlimited = unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut lim) } == 0
        && lim.rlim_cur == libc::RLIM_INFINITY;
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    let flags = if unlimited || root {
        libc::MCL_CURRENT | libc::MCL_FUTURE
    } else {
        libc::MCL_CURRENT
    };
    // SAFETY: mlockall takes flags only.
    if unsafe { libc::mlockall(flags) } != 0 {
        let e = std::io::Error::last_os_error();
        return Some(format!(
            "memory not locked ({e}): a page fault may stall the loop"
        ));
    }
    if flags & libc::MCL_FUTURE == 0 {
        return Some(format!(
            "RLIMIT_MEMLOCK is {} bytes: the pages in use are locked, later allocations are not",
            lim.rlim_cur
        ));
    }
    None
}

#[cfg(target_os = "linux")]
fn set_timer_slack() {
    // SAFETY: PR_SET_TIMERSLACK takes one integer argument and affects the calling thread only.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
}

#[cfg(not(target_os = "linux"))]
fn set_timer_slack() {}

/// Touches `bytes` of stack so that the loop's stack pages are resident
/// (and locked, after mlockall) before the first deadline.
pub(crate) fn prefault_stack() {
    let mut buf = [0u8; 64 * 1024];
    for i in (0..buf.len()).step_by(4096) {
        // SAFETY: `i` is within `buf`; the volatile write keeps the touch from being optimised away.
        unsafe { std::ptr::write_volatile(buf.as_mut_ptr().add(i), 1) };
    }
    std::hint::black_box(&buf);
}
