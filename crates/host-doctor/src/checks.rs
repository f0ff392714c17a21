//! The static checks: what `/proc` and `/sys` say about this host, each a [`Finding`].
//!
//! Every parser takes the file's text, so that the tests feed it fixed text; the real
//! files are read once, by [`HostFiles::read`], and the permissions by
//! [`Permissions::probe`] ([`super::sources`]). [`static_findings`] turns both into
//! findings, one function per finding.
//!
//! A little over 600 lines: about 400 of checks and 200 of their tests, which feed each
//! check the text it parses; the two stay together.

use node_runtime::rt::RtBudget;

use super::sources::{HostFiles, Permissions};
use super::{Finding, Severity};

/// A kernel CPU list (`0-3,5,7-8`; empty or blank: none), sorted; `None` if malformed.
pub fn parse_cpu_list(text: &str) -> Option<Vec<usize>> {
    let mut out = Vec::new();
    for part in text.trim().split(',').filter(|p| !p.trim().is_empty()) {
        let part = part.trim();
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b): (usize, usize) = (a.parse().ok()?, b.parse().ok()?);
                if a > b {
                    return None;
                }
                out.extend(a..=b);
            }
            None => out.push(part.parse().ok()?),
        }
    }
    out.sort_unstable();
    out.dedup();
    Some(out)
}

/// The value of `key=` on a kernel command line (`None` when the key is not there).
pub fn cmdline_value<'a>(cmdline: &'a str, key: &str) -> Option<&'a str> {
    cmdline
        .split_ascii_whitespace()
        .take_while(|w| *w != "--") // after `--`: arguments of init, not the kernel's
        .find_map(|w| w.strip_prefix(key)?.strip_prefix('='))
}

/// The physical cores among the CPUs whose sibling lists are given: CPUs that share a
/// `thread_siblings_list` are SMT threads of one core. An unreadable list counts as a
/// core of its own.
pub fn physical_cores(siblings: &[Option<String>]) -> usize {
    let mut seen: Vec<Vec<usize>> = Vec::new();
    let mut unknown = 0;
    for s in siblings {
        match s.as_deref().and_then(parse_cpu_list) {
            Some(l) if !l.is_empty() => {
                if !seen.contains(&l) {
                    seen.push(l);
                }
            }
            _ => unknown += 1,
        }
    }
    seen.len() + unknown
}

/// Whether `/proc/cpuinfo` has the `hypervisor` flag (this kernel runs in a VM).
pub fn has_hypervisor_flag(cpuinfo: &str) -> bool {
    cpuinfo
        .lines()
        .filter(|l| l.starts_with("flags"))
        .any(|l| l.split_ascii_whitespace().any(|f| f == "hypervisor"))
}

/// The governors in use, each once, in CPU order (empty: no cpufreq driver).
pub fn governors(per_cpu: &[Option<String>]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for g in per_cpu.iter().flatten().map(|g| g.trim().to_string()) {
        if !g.is_empty() && !out.contains(&g) {
            out.push(g);
        }
    }
    out
}

fn list_text(cpus: &[usize]) -> String {
    cpus.iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

/// The CPUs to isolate for the loop: the last two (plant and servo), leaving the first
/// ones to the kernel; `None` when the host has too few CPUs to spare two.
fn loop_cpus(cpus_online: usize) -> Option<String> {
    (cpus_online >= 3).then(|| format!("{},{}", cpus_online - 2, cpus_online - 1))
}

fn isolation_fix(cpus_online: usize, params: &str) -> String {
    match loop_cpus(cpus_online) {
        Some(l) => {
            let p: Vec<String> = params.split(' ').map(|k| format!("{k}={l}")).collect();
            format!(
                "{} on the kernel command line, and the nodes there ([cpu] plant, servo = {l})",
                p.join(" ")
            )
        }
        None => format!(
            "a host with 3 or more cores: with {cpus_online}, isolating the loop's two \
             leaves the kernel none; then {params} for the loop's two CPUs"
        ),
    }
}

fn finding(name: &str, severity: Severity, observed: String, fix: &str) -> Finding {
    Finding::new(name, severity, observed, fix)
}

/// Every static finding, in the order of the report.
pub fn static_findings(f: &HostFiles, p: &Permissions) -> Vec<Finding> {
    let mut out = vec![cores(f)];
    out.extend(isolation(f));
    out.extend([
        rcu_nocbs(f),
        rt_throttling(f),
        sched_fifo(p),
        memlock(p),
        cpufreq_governor(f),
        cpuidle(f),
        clocksource(f),
        virtual_machine(f),
    ]);
    out
}

/// Physical cores: two that are not SMT siblings, for plant and servo.
fn cores(f: &HostFiles) -> Finding {
    let n = f.cpus_online;
    let cores = physical_cores(&f.thread_siblings);
    let (sev, observed) = if cores < 2 {
        (
            Severity::Blocks,
            format!(
                "{n} CPUs online, {cores} physical core: plant and servo need two cores that \
                 are not SMT siblings"
            ),
        )
    } else if cores < n {
        (
            Severity::Degrades,
            format!(
                "{n} CPUs online, {cores} physical cores (SMT): a sibling that runs anything \
                 slows the loop's core"
            ),
        )
    } else {
        (
            Severity::Ok,
            format!("{n} CPUs online, {cores} physical cores, no SMT"),
        )
    };
    finding(
        "cores",
        sev,
        observed,
        if cores < 2 {
            "a machine or VM with at least 2 cores that are not SMT siblings"
        } else {
            "nosmt on the kernel command line, or give plant and servo CPUs of different cores whose siblings are idle"
        },
    )
}

/// `isolcpus` and `nohz_full`: the loop's two CPUs kept from other tasks and from the tick.
fn isolation(f: &HostFiles) -> Vec<Finding> {
    let n = f.cpus_online;
    let mut out = Vec::new();
    for (name, text, params) in [
        ("isolcpus", &f.isolated, "isolcpus nohz_full rcu_nocbs"),
        ("nohz_full", &f.nohz_full, "nohz_full"),
    ] {
        let cpus = text.as_deref().and_then(parse_cpu_list).unwrap_or_default();
        let (sev, observed) = match cpus.len() {
            0 if text.is_none() && name == "nohz_full" => (
                Severity::Degrades,
                "not built in (no /sys/devices/system/cpu/nohz_full): the scheduler tick \
                 interrupts every CPU"
                    .to_string(),
            ),
            0 => (Severity::Degrades, "no CPU".to_string()),
            1 => (
                Severity::Degrades,
                format!("only cpu {}: plant and servo need two", list_text(&cpus)),
            ),
            _ => (Severity::Ok, format!("cpus {}", list_text(&cpus))),
        };
        let observed = match name {
            "isolcpus" if sev != Severity::Ok => {
                format!("{observed} isolated: the loop's CPUs are shared with every other task")
            }
            _ => observed,
        };
        out.push(finding(name, sev, observed, &isolation_fix(n, params)));
    }

    out
}

/// `rcu_nocbs`: RCU callbacks kept off the loop's CPUs.
fn rcu_nocbs(f: &HostFiles) -> Finding {
    let n = f.cpus_online;
    let nocbs = f
        .cmdline
        .as_deref()
        .and_then(|c| cmdline_value(c, "rcu_nocbs"));
    match nocbs {
        Some(v) => finding("rcu_nocbs", Severity::Ok, format!("rcu_nocbs={v}"), ""),
        None => finding(
            "rcu_nocbs",
            Severity::Degrades,
            "not on the kernel command line: RCU callbacks run on the loop's CPUs".into(),
            &isolation_fix(n, "rcu_nocbs"),
        ),
    }
}

/// The real-time throttle, which stalls a spinning SCHED_FIFO node.
fn rt_throttling(f: &HostFiles) -> Finding {
    let budget = match (&f.rt_runtime_us, &f.rt_period_us) {
        (Some(r), Some(p)) => RtBudget::parse(r, p),
        _ => None,
    };
    match budget {
        Some(b) if b.throttles() => finding(
            "rt_throttling",
            Severity::Degrades,
            format!(
                "sched_rt_runtime_us {} of sched_rt_period_us {}: a SCHED_FIFO node that \
                 spins stalls {} µs of every period",
                b.runtime_us,
                b.period_us,
                b.period_us - b.runtime_us
            ),
            "echo -1 > /proc/sys/kernel/sched_rt_runtime_us",
        ),
        Some(b) => finding(
            "rt_throttling",
            Severity::Ok,
            format!("off (sched_rt_runtime_us {})", b.runtime_us),
            "",
        ),
        None => finding(
            "rt_throttling",
            Severity::Degrades,
            "unknown: /proc/sys/kernel/sched_rt_runtime_us does not read".into(),
            "check /proc/sys/kernel/sched_rt_runtime_us; echo -1 into it lifts the throttle",
        ),
    }
}

/// Whether the nodes may run SCHED_FIFO.
fn sched_fifo(p: &Permissions) -> Finding {
    match &p.fifo {
        Ok(()) => finding(
            "sched_fifo",
            Severity::Ok,
            format!(
                "permitted (euid {}, RLIMIT_RTPRIO {})",
                p.euid,
                limit_text(p.rtprio_limit)
            ),
            "",
        ),
        Err(e) => finding(
            "sched_fifo",
            Severity::Degrades,
            format!(
                "refused ({e}; euid {}, RLIMIT_RTPRIO {}): the nodes run SCHED_OTHER, \
                 preemptible by any task",
                p.euid,
                limit_text(p.rtprio_limit)
            ),
            "run as root, or grant rtprio 99 (limits.conf) or CAP_SYS_NICE",
        ),
    }
}

/// Whether the nodes may lock their memory.
fn memlock(p: &Permissions) -> Finding {
    let memlock_ok = p.euid == 0 || p.memlock_limit_bytes == u64::MAX;
    finding(
        "memlock",
        if memlock_ok {
            Severity::Ok
        } else {
            Severity::Degrades
        },
        if memlock_ok {
            format!(
                "permitted (euid {}, RLIMIT_MEMLOCK {})",
                p.euid,
                bytes_text(p.memlock_limit_bytes)
            )
        } else {
            format!(
                "RLIMIT_MEMLOCK {}: mlockall of a node's buffers fails, and a page fault \
                 costs a tick",
                bytes_text(p.memlock_limit_bytes)
            )
        },
        "ulimit -l unlimited (memlock in limits.conf), or run as root",
    )
}

/// The cpufreq governors in use.
fn cpufreq_governor(f: &HostFiles) -> Finding {
    let govs = governors(&f.governors);
    let slow: Vec<&String> = govs.iter().filter(|g| *g != "performance").collect();
    if govs.is_empty() {
        finding(
            "cpufreq_governor",
            Severity::Ok,
            "no cpufreq driver (typical of a VM: the host decides the frequency)".into(),
            "",
        )
    } else if slow.is_empty() {
        finding("cpufreq_governor", Severity::Ok, "performance".into(), "")
    } else {
        finding(
            "cpufreq_governor",
            Severity::Degrades,
            format!("{}: the clock slows down between bursts", govs.join(", ")),
            "cpupower frequency-set -g performance",
        )
    }
}

/// The cpuidle driver.
fn cpuidle(f: &HostFiles) -> Finding {
    let idle = f.cpuidle_driver.as_deref().map(str::trim);
    match idle {
        Some("haltpoll") => finding(
            "cpuidle",
            Severity::Degrades,
            "haltpoll: a KVM guest's idle driver, the vCPUs share a host".into(),
            "run on bare metal or a VM with dedicated vCPUs",
        ),
        Some(d) if !d.is_empty() && d != "none" => {
            finding("cpuidle", Severity::Ok, d.to_string(), "")
        }
        _ => finding("cpuidle", Severity::Ok, "no cpuidle driver".into(), ""),
    }
}

/// The clock source every clock read goes through.
fn clocksource(f: &HostFiles) -> Finding {
    let cs = f.clocksource.as_deref().map(str::trim).unwrap_or("unknown");
    match cs {
        "tsc" => finding("clocksource", Severity::Ok, "tsc".into(), ""),
        "kvm-clock" => finding(
            "clocksource",
            Severity::Ok,
            "kvm-clock (acceptable: read in the vDSO, a little slower than tsc)".into(),
            "",
        ),
        other => finding(
            "clocksource",
            Severity::Degrades,
            format!("{other}: every clock read is a slow path (µs, not ns)"),
            "clocksource=tsc on the kernel command line (tsc=reliable if the kernel distrusts it)",
        ),
    }
}

/// Whether this kernel runs in a VM.
fn virtual_machine(f: &HostFiles) -> Finding {
    let vm = f.cpuinfo.as_deref().is_some_and(has_hypervisor_flag);
    finding(
        "virtual_machine",
        Severity::Ok,
        if vm {
            "yes (cpuinfo's hypervisor flag): the host can take a vCPU at any time; the gap \
             probe measures how often (steal)"
                .into()
        } else {
            "no hypervisor flag: bare metal".into()
        },
        "",
    )
}

fn limit_text(v: u64) -> String {
    if v == u64::MAX {
        "unlimited".into()
    } else {
        v.to_string()
    }
}

fn bytes_text(v: u64) -> String {
    if v == u64::MAX {
        "unlimited".into()
    } else {
        format!("{} KiB", v / 1024)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // What this 2-vCPU Firecracker guest shows, trimmed.
    const CMDLINE: &str = "mitigations=auto console=ttyS0 quiet reboot=k panic=1 \
        cpuidle_haltpoll.force=1 haltpoll.guest_halt_poll_ns=0 rdinit=/process_api -- \
        --firecracker-init --addr 0.0.0.0:2024 rcu_nocbs=9\n";
    const CPUINFO: &str = "processor\t: 0\nvendor_id\t: AuthenticAMD\n\
        model name\t: AMD EPYC 7B13\nflags\t\t: fpu vme de pse tsc msr pae mce cx8 apic sep \
        mtrr pge mca cmov pat pse36 clflush mmx fxsr sse sse2 ht syscall nx mmxext \
        fxsr_opt pdpe1gb rdtscp lm constant_tsc rep_good nopl nonstop_tsc cpuid \
        extd_apicid tsc_known_freq pni pclmulqdq ssse3 fma cx16 pcid sse4_1 sse4_2 \
        x2apic movbe popcnt aes xsave avx f16c rdrand hypervisor lahf_lm cmp_legacy\n\
        bugs\t\t: sysret_ss_attrs spectre_v1\n";

    fn this_vm() -> HostFiles {
        HostFiles {
            cpus_online: 2,
            thread_siblings: vec![Some("0\n".into()), Some("1\n".into())],
            isolated: Some("\n".into()),
            nohz_full: None,
            cmdline: Some(CMDLINE.into()),
            rt_runtime_us: Some("950000\n".into()),
            rt_period_us: Some("1000000\n".into()),
            governors: vec![None, None],
            cpuidle_driver: Some("haltpoll\n".into()),
            clocksource: Some("tsc\n".into()),
            cpuinfo: Some(CPUINFO.into()),
        }
    }

    fn root() -> Permissions {
        Permissions {
            euid: 0,
            rtprio_limit: 0,
            memlock_limit_bytes: 8 << 20,
            fifo: Ok(()),
        }
    }

    fn get<'a>(f: &'a [Finding], name: &str) -> &'a Finding {
        f.iter().find(|x| x.name == name).unwrap()
    }

    #[test]
    fn cpu_lists_parse_as_the_kernel_writes_them() {
        assert_eq!(
            parse_cpu_list("0-3,5,7-8\n"),
            Some(vec![0, 1, 2, 3, 5, 7, 8])
        );
        assert_eq!(parse_cpu_list("\n"), Some(vec![]));
        assert_eq!(parse_cpu_list("2,3"), Some(vec![2, 3]));
        assert_eq!(parse_cpu_list("3-1"), None);
        assert_eq!(parse_cpu_list("x"), None);
    }

    #[test]
    fn a_cmdline_value_is_the_kernels_not_inits() {
        assert_eq!(
            cmdline_value(CMDLINE, "rcu_nocbs"),
            None,
            "after --: init's"
        );
        assert_eq!(cmdline_value(CMDLINE, "reboot"), Some("k"));
        let tuned = "BOOT_IMAGE=/vmlinuz isolcpus=2,3 nohz_full=2,3 rcu_nocbs=2,3 quiet\n";
        assert_eq!(cmdline_value(tuned, "rcu_nocbs"), Some("2,3"));
        assert_eq!(
            cmdline_value(tuned, "nohz"),
            None,
            "a prefix is not the key"
        );
    }

    #[test]
    fn smt_siblings_are_one_core() {
        // A 4-thread, 2-core host lists each core's pair on both of its threads.
        let smt: Vec<Option<String>> = ["0,2\n", "1,3\n", "0,2\n", "1,3\n"]
            .iter()
            .map(|s| Some(s.to_string()))
            .collect();
        assert_eq!(physical_cores(&smt), 2);
        assert_eq!(
            physical_cores(&[Some("0-1\n".into()), Some("0-1\n".into())]),
            1
        );
        assert_eq!(physical_cores(&this_vm().thread_siblings), 2);
        assert_eq!(physical_cores(&[None, None]), 2, "unreadable: a core each");
    }

    #[test]
    fn the_hypervisor_flag_and_the_governors_are_read() {
        assert!(has_hypervisor_flag(CPUINFO));
        assert!(!has_hypervisor_flag(&CPUINFO.replace(" hypervisor", "")));
        let g = [
            Some("powersave\n".into()),
            Some("performance\n".into()),
            Some("powersave\n".into()),
        ];
        assert_eq!(governors(&g), vec!["powersave", "performance"]);
        assert!(governors(&[None, None]).is_empty());
    }

    #[test]
    fn this_vm_degrades_on_isolation_throttling_and_haltpoll() {
        let f = static_findings(&this_vm(), &root());
        for name in [
            "isolcpus",
            "nohz_full",
            "rcu_nocbs",
            "rt_throttling",
            "cpuidle",
        ] {
            assert_eq!(get(&f, name).severity, Severity::Degrades, "{name}: {f:?}");
        }
        for name in [
            "cores",
            "sched_fifo",
            "memlock",
            "cpufreq_governor",
            "clocksource",
        ] {
            assert_eq!(get(&f, name).severity, Severity::Ok, "{name}: {f:?}");
        }
        assert!(get(&f, "virtual_machine").observed.starts_with("yes"));
        assert!(get(&f, "rt_throttling")
            .observed
            .contains("stalls 50000 µs"));
        assert_eq!(
            get(&f, "rt_throttling").fix,
            "echo -1 > /proc/sys/kernel/sched_rt_runtime_us"
        );
        // Two CPUs: isolating both leaves the kernel none, and the fix says so.
        assert!(get(&f, "isolcpus")
            .fix
            .starts_with("a host with 3 or more cores"));
        for x in &f {
            assert_eq!(x.severity == Severity::Ok, x.fix.is_empty(), "{x:?}");
        }
    }

    #[test]
    fn a_tuned_host_passes_and_a_bad_one_names_each_fix() {
        let tuned = HostFiles {
            cpus_online: 4,
            thread_siblings: (0..4).map(|c| Some(format!("{c}\n"))).collect(),
            isolated: Some("2-3\n".into()),
            nohz_full: Some("2-3\n".into()),
            cmdline: Some("BOOT_IMAGE=/vmlinuz isolcpus=2,3 nohz_full=2,3 rcu_nocbs=2,3\n".into()),
            rt_runtime_us: Some("-1\n".into()),
            rt_period_us: Some("1000000\n".into()),
            governors: vec![Some("performance\n".into()); 4],
            cpuidle_driver: Some("intel_idle\n".into()),
            clocksource: Some("tsc\n".into()),
            cpuinfo: Some(CPUINFO.replace(" hypervisor", "")),
        };
        let f = static_findings(&tuned, &root());
        assert!(f.iter().all(|x| x.severity == Severity::Ok), "{f:?}");

        let bad = HostFiles {
            cpus_online: 4,
            thread_siblings: vec![
                Some("0,2\n".into()),
                Some("1,3\n".into()),
                Some("0,2\n".into()),
                Some("1,3\n".into()),
            ],
            governors: vec![Some("powersave\n".into()); 4],
            clocksource: Some("hpet\n".into()),
            ..tuned.clone()
        };
        let unprivileged = Permissions {
            euid: 1000,
            rtprio_limit: 0,
            memlock_limit_bytes: 8 << 20,
            fifo: Err("Operation not permitted (os error 1)".into()),
        };
        let f = static_findings(&bad, &unprivileged);
        assert_eq!(get(&f, "cores").severity, Severity::Degrades);
        assert_eq!(
            get(&f, "cpufreq_governor").fix,
            "cpupower frequency-set -g performance"
        );
        assert!(get(&f, "clocksource").fix.starts_with("clocksource=tsc"));
        assert!(get(&f, "sched_fifo")
            .observed
            .starts_with("refused (Operation not permitted"));
        assert!(get(&f, "memlock")
            .observed
            .starts_with("RLIMIT_MEMLOCK 8192 KiB"));

        let one_core = HostFiles {
            cpus_online: 1,
            thread_siblings: vec![Some("0\n".into())],
            ..tuned
        };
        let f = static_findings(&one_core, &root());
        assert_eq!(get(&f, "cores").severity, Severity::Blocks);
    }

    #[test]
    fn the_isolation_fix_names_the_last_two_cpus() {
        let mut four = this_vm();
        four.cpus_online = 4;
        let f = static_findings(&four, &root());
        assert_eq!(
            get(&f, "isolcpus").fix,
            "isolcpus=2,3 nohz_full=2,3 rcu_nocbs=2,3 on the kernel command line, and the \
             nodes there ([cpu] plant, servo = 2,3)"
        );
    }
}
