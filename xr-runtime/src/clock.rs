//! XrTime is CLOCK_MONOTONIC in nanoseconds (what XR_KHR_convert_timespec_time converts to).

/// Now, as XrTime nanoseconds.
pub(crate) fn now_ns() -> i64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    timespec_to_ns(&ts)
}

pub(crate) fn timespec_to_ns(ts: &libc::timespec) -> i64 {
    ts.tv_sec * 1_000_000_000 + ts.tv_nsec
}

pub(crate) fn ns_to_timespec(t: i64) -> libc::timespec {
    libc::timespec {
        tv_sec: t.div_euclid(1_000_000_000) as libc::time_t,
        tv_nsec: t.rem_euclid(1_000_000_000) as libc::c_long,
    }
}

/// Sleeps until the monotonic clock reaches `t` (absolute; immune to early wake-ups).
pub(crate) fn sleep_until(t: i64) {
    let ts = ns_to_timespec(t);
    loop {
        // SAFETY: `ts` is a valid timespec; the remainder pointer may be null with TIMER_ABSTIME.
        let r = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if r != libc::EINTR {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn timespec_round_trip() {
        for t in [0_i64, 1, 999_999_999, 1_000_000_000, 123_456_789_012] {
            assert_eq!(super::timespec_to_ns(&super::ns_to_timespec(t)), t);
        }
    }
}
