//! How far a trial's loop has run: the plant's truths, counted as the monitor sees them
//! (the trial's processes themselves are [`node_runtime::procs`]).

use std::time::{Duration, Instant};

/// Waits at most `limit` until the plant of `instance` has published `ticks` truths
/// (from when this is called), watching its truth service as the monitor does (a probe
/// node, not one of the loop's, so the instance guard does not count it).
pub fn wait_for_ticks(
    instance: &wire::Instance,
    ticks: u64,
    limit: Duration,
) -> Result<(), String> {
    use loop_ipc::services::{create_node, LOOP_BUFFER};
    let fail = |e: &dyn std::fmt::Display| format!("watching instance {instance}: {e}");
    let node = create_node("probe", instance).map_err(|e| fail(&e))?;
    // The recorder's truth tap alone: no subscriber on the loop's other topics.
    let sub = loop_ipc::Tap::<wire::PlantTruth>::open(&node, instance, LOOP_BUFFER)
        .map_err(|e| fail(&e))?;
    let t0 = Instant::now();
    let mut seen = 0;
    while seen < ticks {
        match sub.receive() {
            Ok(Some(_)) => seen += 1,
            Ok(None) => std::thread::sleep(Duration::from_micros(200)),
            Err(e) => return Err(fail(&format!("{e:?}"))),
        }
        if t0.elapsed() > limit {
            return Err(format!(
                "the plant of instance {instance} published {seen} of {ticks} ticks within {limit:?}"
            ));
        }
    }
    Ok(())
}
