//! What one leg of the round trip costs the CPU, without the crossing between cores:
//! iceoryx2 0.10's publish (`loan_uninit` + write + `send`, as the plant sends a sample)
//! and receive (`receive` + copy out + drop, as the servo takes it), publisher and
//! subscriber in one thread, with one or two subscribers (the servo alone, or the servo
//! and the monitor as in the default scenario). `launch bench` measures the legs across
//! two cores; the difference is the crossing (cache lines moving between cores).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use iceoryx2::port::update_connections::UpdateConnections;
use loop_ipc::services::{create_node, open_pubsub, LOOP_BUFFER};
use wire::{Instance, PositionSample};

fn legs(c: &mut Criterion) {
    let inst = Instance::new(&format!("bench-transport-{}", std::process::id())).unwrap();
    let node = create_node("transport-bench", &inst).unwrap();
    let svc = open_pubsub::<PositionSample>(&node, &inst).unwrap();
    let publisher = svc.publisher_builder().create().unwrap();
    let servo = svc
        .subscriber_builder()
        .buffer_size(LOOP_BUFFER)
        .create()
        .unwrap();
    let mut g = c.benchmark_group("transport");
    let send = |seq: u64| {
        let loan = publisher.loan_uninit().unwrap();
        loan.write_payload(PositionSample {
            seq,
            ..Default::default()
        })
        .send()
        .unwrap();
    };
    let take = |s: &iceoryx2::port::subscriber::Subscriber<
        iceoryx2::service::ipc::Service,
        PositionSample,
        (),
    >| {
        let m = s.receive().unwrap().expect("one waits");
        black_box(*m)
    };
    publisher.update_connections().unwrap();
    let mut seq = 0;
    g.bench_function("publish_then_receive_one_subscriber", |b| {
        b.iter(|| {
            seq += 1;
            send(seq);
            take(&servo)
        })
    });
    g.bench_function("receive_nothing_waiting", |b| {
        b.iter(|| black_box(servo.receive().unwrap().is_none()))
    });
    let monitor = svc
        .subscriber_builder()
        .buffer_size(LOOP_BUFFER)
        .create()
        .unwrap();
    publisher.update_connections().unwrap();
    g.bench_function("publish_then_receive_two_subscribers", |b| {
        b.iter(|| {
            seq += 1;
            send(seq);
            take(&monitor);
            take(&servo)
        })
    });
    g.finish();
}

criterion_group!(benches, legs);
criterion_main!(benches);
