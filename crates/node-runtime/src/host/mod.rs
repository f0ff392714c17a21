//! What machine this is: CPUs, CPU model, kernel; and where a thread's time went
//! ([`sched`]: on a CPU, waiting for one, or taken by the hypervisor).

pub mod sched;

/// Number of CPUs online now.
pub fn cpus_online() -> usize {
    // SAFETY: sysconf is always safe to call.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    if n < 1 {
        1
    } else {
        n as usize
    }
}

/// The CPU's model name from `/proc/cpuinfo` (`unknown CPU` where it has none).
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

/// The kernel release (`/proc/sys/kernel/osrelease`).
pub fn kernel_release() -> String {
    std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown kernel".into())
}

/// The machine in one line: `AMD EPYC 7B13, 2 cores, Linux 6.18.44`.
pub fn machine_line() -> String {
    format!(
        "{}, {} cores, Linux {}",
        cpu_model(),
        cpus_online(),
        kernel_release()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_machine_has_a_cpu_and_a_kernel() {
        assert!(cpus_online() >= 1);
        assert!(!kernel_release().is_empty());
        assert!(machine_line().contains(" cores, Linux "));
    }
}
