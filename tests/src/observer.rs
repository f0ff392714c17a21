//! `foreign-observer`: a live reader of an instance's `sample` service, as another
//! program would write one (the official iceoryx2 Python binding's default node, say):
//! its iceoryx2 node has no name, so nothing but the service's own node list ties it to
//! the instance. The end-to-end tests start it beside a run to check that an observer
//! still subscribed when the run ends is told from a leak.
//!
//! `foreign-observer INSTANCE`: opens (or creates) the instance's `sample` service with
//! the loop's quality of service, subscribes, prints `subscribed` on stdout, and reads
//! samples until its stdin closes (or 120 s, a watchdog); then prints `received N` and
//! ends with 0, dropping its node and subscriber (iceoryx2 removes what it alone held).

use std::io::{BufRead, Write};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use wire::{Instance, PositionSample, Topic};

/// The longest an observer runs, whatever its stdin does.
const WATCHDOG: Duration = Duration::from_secs(120);

fn main() -> ExitCode {
    let Some(name) = std::env::args().nth(1) else {
        eprintln!("usage: foreign-observer INSTANCE");
        return ExitCode::from(2);
    };
    match run(&name) {
        Ok(n) => {
            println!("received {n}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("foreign-observer: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(name: &str) -> Result<u64, String> {
    let instance = Instance::new(name).map_err(|e| e.to_string())?;
    loop_ipc::services::quiet_iceoryx2_log();
    let node = NodeBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| format!("node: {e:?}"))?;
    let service = loop_ipc::services::open_pubsub::<PositionSample>(&node, &instance)
        .map_err(|e| e.to_string())?;
    let subscriber = service
        .subscriber_builder()
        .buffer_size(Topic::Sample.max_buffer())
        .create()
        .map_err(|e| format!("subscriber: {e:?}"))?;
    println!("subscribed");
    let _ = std::io::stdout().flush();

    let done = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&done);
    std::thread::spawn(move || {
        for _ in std::io::stdin().lock().lines() {}
        flag.store(true, Ordering::Relaxed);
    });
    let t0 = Instant::now();
    let mut received = 0u64;
    while !done.load(Ordering::Relaxed) && t0.elapsed() < WATCHDOG {
        while let Some(_sample) = subscriber
            .receive()
            .map_err(|e| format!("receive: {e:?}"))?
        {
            received += 1;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(received)
}
