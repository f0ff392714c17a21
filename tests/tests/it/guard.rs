//! One loop per instance, stale resources of a killed run, and who may open them: the
//! instance guard with the real node processes.

use std::collections::BTreeSet;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use crate::common::*;
use launch::procs::scan::of_instance;
use launch::procs::Child;

fn long_realtime(dir: &Scratch, inst: &str) -> PathBuf {
    let text = format!(
        r#"
name = "long"
instance = "{inst}"
clock = "realtime"
samples = 400000

[realtime]
lock_memory = false
"#
    );
    scenario(dir, "long", &text)
}

fn short_lockstep(dir: &Scratch, inst: &str) -> PathBuf {
    let text = format!(
        r#"
name = "short"
instance = "{inst}"
clock = "lockstep"
samples = 2000

[[seek]]
at_sample = 100
yr_um = 1.0

[monitor]
enabled = false
"#
    );
    scenario(dir, "short", &text)
}

/// Starts a long real-time run and waits until both nodes are up (the launcher's output
/// in `first.out` / `first.err` of `dir`).
fn start_long_run(dir: &Scratch, inst: &str) -> Child {
    let file = long_realtime(dir, inst);
    let out = dir.path("first");
    let run = [
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let child = spawn(dir, "first-launch", &run);
    let up = wait_until(Duration::from_secs(20), || of_instance(inst).len() >= 2)
        && wait_until(Duration::from_secs(20), || services_exist(inst));
    assert!(up, "the first run did not start");
    // The plant is the last to start: wait for its node too.
    std::thread::sleep(Duration::from_millis(500));
    child
}

/// SIGINT to a launcher; its exit code.
fn interrupt(mut child: Child) -> Option<i32> {
    child.signal(libc::SIGINT);
    // A watchdog against a hang, not a speed limit.
    match child.wait(Duration::from_secs(30)) {
        Ok(st) => st.code(),
        Err(e) => panic!("the launcher did not end after SIGINT: {e}"),
    }
}

#[test]
fn a_second_run_on_a_busy_instance_is_refused_before_it_starts_anything() {
    let _serial = serial();
    let dir = Scratch::new("busy");
    let inst = unique("busy");
    let first = start_long_run(&dir, &inst);
    let pids = of_instance(&inst);

    let second_out = dir.path("second");
    let file = short_lockstep(&dir, &inst);
    let o = launch(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        second_out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(15), "{}", explain(&o));
    assert!(
        err.contains(&format!("instance `{inst}` is in use by")),
        "{err}"
    );
    for role in ["launch", "servo", "plant"] {
        assert!(
            err.contains(&format!("{role}.{inst} (pid ")),
            "{role}: {err}"
        );
    }
    assert!(!err.contains("left behind"), "{err}");
    assert!(
        !second_out.exists(),
        "the refused run made its run directory"
    );
    // The running loop was not touched: the same processes, still running.
    assert_eq!(of_instance(&inst), pids);

    // A plant-node or servo-node started by hand refuses the second plant or servo too.
    let o = launch(&[
        "plant-node",
        "run",
        "--instance",
        &inst,
        "--clock",
        "lockstep",
        "--samples",
        "10",
        "--peer-timeout-s",
        "2",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(15), "{}", explain(&o));
    assert!(err.contains(&format!("plant.{inst} (pid ")), "{err}");
    let o = launch(&[
        "servo-node",
        "run",
        "--instance",
        &inst,
        "--peer-timeout-s",
        "2",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{}", explain(&o));
    assert!(err.contains(&format!("servo.{inst} (pid ")), "{err}");
    assert_eq!(of_instance(&inst), pids);

    // The first run ends as an interrupted run ends, with nothing left (never 14).
    assert_eq!(interrupt(first), Some(130));
    assert!(of_instance(&inst).is_empty());
    assert!(!services_exist(&inst));
}

#[test]
fn a_run_after_a_killed_node_removes_its_stale_resources_and_says_so() {
    let _serial = serial();
    let dir = Scratch::new("stale");
    let inst = unique("stale");
    // A servo waiting for its plant, killed outright: its node and services stay behind.
    let args = [
        "servo-node",
        "run",
        "--instance",
        &inst,
        "--peer-timeout-s",
        "60",
    ];
    let mut servo = spawn(&dir, "servo", &args);
    assert!(
        wait_until(Duration::from_secs(20), || services_exist(&inst)),
        "the servo did not start"
    );
    // Killed once its ports are all up (a node killed while it creates them can leave a
    // half-made node directory that iceoryx2's cleanup refuses, said on stderr).
    std::thread::sleep(Duration::from_millis(1000));
    let pid = servo.pid();
    servo.kill();
    assert!(services_exist(&inst), "a killed servo leaves its services");

    let file = short_lockstep(&dir, &inst);
    let out = dir.path("run");
    let o = launch(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{}", explain(&o));
    assert!(
        err.contains("removed the stale resources of 1 dead node")
            && err.contains(&format!("servo.{inst} (pid {pid})")),
        "{err}"
    );
    assert_eq!(traces(&out).0.len(), 2000);
    assert!(!services_exist(&inst));
}

/// Every file and directory under `root` (recursively), or nothing if it does not exist.
fn entries_under(root: &Path, out: &mut BTreeSet<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(root) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if e.file_type().is_ok_and(|t| t.is_dir()) {
            entries_under(&p, out);
        }
        out.insert(p);
    }
}

fn iceoryx2_entries() -> BTreeSet<PathBuf> {
    let mut out = BTreeSet::new();
    entries_under(Path::new("/dev/shm"), &mut out);
    entries_under(Path::new("/tmp/iceoryx2"), &mut out);
    out
}

/// The entries of `paths` that grant the group or others more than they should, with
/// their mode (entries gone since are skipped): a file anything at all; a directory
/// (iceoryx2 makes its node directories 0750) write access for the group or anything
/// for others. iceoryx2's one machine-wide node counter (`…_node.0_10_0.global_mgmt`,
/// created 0666 on purpose with `enable_global_access`, shared by every node of every
/// user and instance, holding no message) is no resource of an instance.
fn open_to_others(paths: &BTreeSet<PathBuf>) -> Vec<(PathBuf, u32)> {
    paths
        .iter()
        .filter(|p| !p.to_string_lossy().ends_with(".global_mgmt"))
        .filter_map(|p| {
            let meta = std::fs::symlink_metadata(p).ok()?;
            let mode = meta.permissions().mode() & 0o7777;
            let too_open = if meta.is_dir() {
                mode & 0o027 != 0
            } else {
                mode & 0o077 != 0
            };
            too_open.then(|| (p.clone(), mode))
        })
        .collect()
}

#[test]
fn a_running_instance_shares_no_resource_with_other_users() {
    let _serial = serial();
    // The check itself catches a file that others may read.
    let probe = Scratch::new("mode");
    let f = probe.path("f");
    std::fs::write(&f, b"x").unwrap();
    std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o644)).unwrap();
    assert_eq!(open_to_others(&[f.clone()].into()), vec![(f, 0o644)]);
    let d = probe.path("d");
    std::fs::create_dir(&d).unwrap();
    std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o755)).unwrap();
    assert_eq!(open_to_others(&[d.clone()].into()), vec![(d, 0o755)]);

    let dir = Scratch::new("perm");
    let inst = unique("perm");
    let before = iceoryx2_entries();
    let run = start_long_run(&dir, &inst);
    let during = iceoryx2_entries();
    let new: BTreeSet<PathBuf> = during.difference(&before).cloned().collect();
    let open = open_to_others(&new);
    let code = interrupt(run);
    assert!(
        new.len() >= 5,
        "the running instance made only {new:?} in /dev/shm and /tmp/iceoryx2"
    );
    assert!(
        open.is_empty(),
        "resources of instance {inst} open to the group or others: {open:?}"
    );
    assert_eq!(code, Some(130));
    assert!(!services_exist(&inst));
    // Everything the run made is gone with it (the directories iceoryx2 keeps for
    // every user, and its machine-wide node counter, aside).
    let kept = |p: &&PathBuf| {
        p.exists()
            && !p.to_string_lossy().ends_with(".global_mgmt")
            && ![
                "/tmp/iceoryx2",
                "/tmp/iceoryx2/nodes",
                "/tmp/iceoryx2/services",
            ]
            .contains(&p.to_str().unwrap_or(""))
    };
    assert!(
        wait_until(Duration::from_secs(5), || new.iter().filter(kept).count()
            == 0),
        "left behind: {:?}",
        new.iter().filter(kept).collect::<Vec<_>>()
    );
}

#[test]
fn a_dead_servo_never_blocks_the_servo_started_after_it() {
    let _serial = serial();
    let inst = unique("takeover");
    let start = |timeout_s: &str| {
        Command::new(exe())
            .args([
                "servo-node",
                "run",
                "--instance",
                &inst,
                "--peer-timeout-s",
                timeout_s,
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let mut first = start("60");
    assert!(
        wait_until(Duration::from_secs(20), || services_exist(&inst)),
        "the servo did not start"
    );
    std::thread::sleep(Duration::from_millis(1000));
    let pid = first.id();
    // SAFETY: killing our own child.
    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
    first.wait().unwrap();
    // The second servo is not refused: it cleans the dead one's resources, says so, and
    // waits for its plant (none comes: the peer timeout, exit 3).
    let o = start("1").wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{}", explain(&o));
    assert!(!err.contains("is in use by"), "{err}");
    assert!(
        err.contains(&format!("servo.{inst} (pid {pid})")) && err.contains("removed the stale"),
        "{err}"
    );
    assert!(!services_exist(&inst));
}

/// Starts the foreign observer on `inst` and waits until it has subscribed.
fn start_observer(
    inst: &str,
) -> (
    std::process::Child,
    std::io::Lines<std::io::BufReader<std::process::ChildStdout>>,
) {
    use std::io::BufRead;
    let mut child = Command::new(env!("CARGO_BIN_EXE_foreign-observer"))
        .arg(inst)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    let first = lines.next().expect("the observer prints a line").unwrap();
    assert_eq!(first, "subscribed");
    (child, lines)
}

#[test]
fn an_observer_still_subscribed_when_the_run_ends_is_named_and_fails_nothing() {
    // A live reader of the `sample` service, its node unnamed as another program's (the
    // Python binding's default), attached before the run and still there after it.
    let _serial = serial();
    let dir = Scratch::new("observer");
    let inst = unique("obs");
    let (mut observer, mut lines) = start_observer(&inst);
    let pid = observer.id();
    let file = short_lockstep(&dir, &inst);
    let out = dir.path("run");
    let o = launch(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    // Exit 0 (never 14: the resources are the observer's, not a leak), the holder named
    // with its pid and executable, and what it holds.
    assert!(o.status.success(), "{}", explain(&o));
    assert!(!err.contains("left behind"), "{err}");
    assert!(
        err.contains(&format!(
            "an unnamed node (pid {pid}, foreign-observer) on hdd-servo/{inst}/sample"
        )),
        "{err}"
    );
    assert_eq!(traces(&out).0.len(), 2000);
    assert!(
        services_exist(&inst),
        "the observer still holds its service"
    );

    // It ends as programs end: what it alone held goes with it.
    drop(observer.stdin.take());
    assert!(observer.wait().unwrap().success());
    let last = lines.next().unwrap().unwrap();
    let n: u64 = last
        .strip_prefix("received ")
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{last}"));
    assert!(n > 0 && n <= 2000, "{last}");
    assert!(
        wait_until(Duration::from_secs(5), || !services_exist(&inst)),
        "the observer's service outlived it"
    );
}

#[test]
fn an_observer_killed_after_a_run_is_cleaned_at_the_next_start() {
    // The observer outlives the run, then is killed: its node and the service it held
    // stay (nobody is there to remove them) until the instance's next run, which
    // removes them, says so, and leaves nothing.
    let _serial = serial();
    let dir = Scratch::new("observer-kill");
    let inst = unique("obsk");
    let (mut observer, _lines) = start_observer(&inst);
    let pid = observer.id();
    let file = short_lockstep(&dir, &inst);
    let o = launch(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        dir.path("first").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", explain(&o));
    observer.kill().unwrap();
    observer.wait().unwrap();
    assert!(
        services_exist(&inst),
        "a killed observer leaves its service"
    );

    let o = launch(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        dir.path("second").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{}", explain(&o));
    assert!(
        err.contains("removed the stale resources of 1 dead node")
            && err.contains(&format!("unnamed node of foreign-observer (pid {pid})")),
        "{err}"
    );
    assert_eq!(traces(&dir.path("second")).0.len(), 2000);
    assert!(!services_exist(&inst));
}
