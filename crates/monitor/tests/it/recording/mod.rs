//! Tests of the monitor's recording side: the `.hgrm` text against HdrHistogram's Java
//! output, the `.hlog` round trip (and Python's and Java's readers of it, required under
//! `CI=true`), the recorder's accounting, join and percentiles, the tracking figures
//! against the metrics, the analysis of complete traces, the plots, the run directory
//! and `monitor report`, and `monitor record` against fake publishers over iceoryx2.

mod common;
mod hgrm;
mod hlog;
mod plots;
mod record;
mod recorder;
mod report;
mod traces;
