//! One `Controller::step` in proposed mode during a 2 µm seek, and with the adaptive
//! notches of `controllers/adaptive.toml` (identifying, and watching the track).
//!
//! The measured positions are recorded beforehand from the same controller closing the
//! loop around a nominal double integrator + second-order PZT (exact ZOH at 40 kHz,
//! no delay: only the controller's cost matters here), so replaying them from a reset
//! reproduces a real seek: PTOS in its nonlinear and linear regions, γ moving from 0 to 1.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use servo_node::{Controller, ControllerConfig};

const SEEK_UM: f64 = 2.0;
const SAMPLES: usize = 40; // 1 ms: the whole seek and its settling

fn record_seek(cfg: &ControllerConfig) -> Vec<f64> {
    // Closed-form ZOH of the double integrator; the PZT by semi-implicit Euler with 100
    // sub-steps per sample: only a realistic load is needed here, not accuracy.
    let ts = cfg.timing.ts_s;
    let (b1, a1, a2, b2) = (
        cfg.plant.b1_um_per_v_s2,
        cfg.plant.a1_per_s2,
        cfg.plant.a2_per_s,
        cfg.plant.b2_um_per_v_s2,
    );
    let mut ctl = Controller::new(cfg).expect("paper config");
    ctl.seek(SEEK_UM).unwrap();
    let (mut yv, mut vv, mut yp, mut vp) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut ys = Vec::with_capacity(SAMPLES);
    for _ in 0..SAMPLES {
        let y = yv + yp;
        ys.push(y);
        let out = ctl.step(y);
        let (u1, u2) = (out.u_vcm_v, out.u_pzt_v);
        yv += vv * ts + 0.5 * b1 * u1 * ts * ts;
        vv += b1 * u1 * ts;
        let h = ts / 100.0;
        for _ in 0..100 {
            let acc = a1 * yp + a2 * vp + b2 * u2;
            vp += acc * h;
            yp += vp * h;
        }
    }
    ys
}

fn bench_step(c: &mut Criterion) {
    let cfg = ControllerConfig::default();
    let ys = record_seek(&cfg);
    let mut ctl = Controller::new(&cfg).expect("paper config");
    ctl.seek(SEEK_UM).unwrap();
    let mut i = 0;
    c.bench_function("controller_step_proposed_seek", |b| {
        b.iter(|| {
            if i == ys.len() {
                i = 0;
                ctl.reset();
                ctl.seek(SEEK_UM).unwrap();
            }
            let out = ctl.step(black_box(ys[i]));
            i += 1;
            black_box(out)
        })
    });
}

/// The adaptive notches' cost (`controllers/adaptive.toml`): while they identify (noise,
/// filters and one RLS step per resonance) and while they watch the track (filters and
/// detectors only). The measured positions are a small deterministic sequence: the cost
/// does not depend on the values.
fn bench_adaptive(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("controllers/adaptive.toml");
    let cfg = ControllerConfig::load(&path).expect("adaptive.toml");
    let id = cfg.adaptive.id_samples(cfg.timing.ts_s);
    let mut ctl = Controller::new(&cfg).expect("adaptive.toml");
    let mut k = 0usize;
    c.bench_function("controller_step_adaptive_identifying", |b| {
        b.iter(|| {
            // Stay inside the identification.
            if k + 1 >= id {
                k = 0;
                ctl.reset();
            }
            k += 1;
            black_box(ctl.step(black_box(1e-3 * (k % 13) as f64)))
        })
    });
    let mut cfg = cfg;
    cfg.adaptive.spin_up_id_ms = 1.0;
    cfg.adaptive.spin_up_quiet_ms = 0.0;
    let mut ctl = Controller::new(&cfg).expect("adaptive.toml");
    for i in 0..100 {
        ctl.step(1e-3 * (i % 13) as f64);
    }
    c.bench_function("controller_step_adaptive_tracking", |b| {
        b.iter(|| {
            k += 1;
            black_box(ctl.step(black_box(1e-3 * (k % 13) as f64)))
        })
    });
}

criterion_group!(benches, bench_step, bench_adaptive);
criterion_main!(benches);
