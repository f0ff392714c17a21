//! Tests of the monitor's recording side: the `.hgrm` text against HdrHistogram's Java
//! output, the `.hlog` round trip (and Python's and Java's readers of it, required under
//! `CI=true`), the recorder's accounting, join and percentiles, the tracking figures
//! against the metrics, the analysis of complete traces, the plots, the run directory
//! and `monitor report`, `monitor record` against fake publishers over iceoryx2, and what
//! it sends out (MCAP read back by Python's `mcap`, required under `CI=true`; the
//! PlotJuggler stream; the view service).

mod common;
mod hgrm;
mod hlog;
mod outputs;
mod plots;
mod record;
mod recorder;
mod report;
mod traces;
