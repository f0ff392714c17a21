//! The contract across nodes: messages arrive intact, instances are isolated, and a node
//! of another contract version is refused with both versions named.

use loop_ipc::services::{create_node, instance_services_exist, open_pubsub};
use test_support::next::PositionSampleNext;
use wire::{Instance, PositionSample, Topic, WireError};

fn unique(tag: &str) -> Instance {
    Instance::new(&format!("wiretest-{tag}-{}", std::process::id())).unwrap()
}

#[test]
fn a_sample_crosses_intact_and_only_within_its_instance() {
    let a = unique("a");
    let b = unique("b");
    let node = create_node("test", &a).unwrap();
    let sa = open_pubsub::<PositionSample>(&node, &a).unwrap();
    let sb = open_pubsub::<PositionSample>(&node, &b).unwrap();
    let sub_a = sa.subscriber_builder().buffer_size(16).create().unwrap();
    let sub_b = sb.subscriber_builder().buffer_size(16).create().unwrap();
    let publ = sa.publisher_builder().create().unwrap();
    let msg = PositionSample {
        seq: 41,
        y_meas_um: -0.1 - 0.2,
        ts_ns: 25_000,
        ..Default::default()
    };
    publ.send_copy(msg).unwrap();
    let got = *sub_a.receive().unwrap().expect("a sample on instance a");
    assert_eq!(got.seq, 41);
    assert_eq!(got.y_meas_um.to_bits(), msg.y_meas_um.to_bits());
    assert!(
        sub_b.receive().unwrap().is_none(),
        "instance b saw instance a's sample"
    );
    drop((sub_a, sub_b, publ, sa, sb, node));
    assert!(!instance_services_exist(&a));
    assert!(!instance_services_exist(&b));
}

#[test]
fn a_peer_of_another_contract_version_is_refused_naming_both() {
    let inst = unique("ver");
    let node = create_node("test", &inst).unwrap();
    let _v1 = open_pubsub::<PositionSample>(&node, &inst).unwrap();
    let err = open_pubsub::<PositionSampleNext>(&node, &inst).unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(err, WireError::ContractMismatch { ours: 4, .. }),
        "{text}"
    );
    assert!(text.contains("v4") && text.contains("v3"), "{text}");
    assert!(text.contains(&inst.service_name(Topic::Sample)), "{text}");
}

#[test]
fn a_service_of_another_version_is_seen_without_opening_it() {
    let inst = unique("speaks");
    assert!(!loop_ipc::service_speaks::<wire::Command>(&inst).unwrap());
    let node = create_node("test", &inst).unwrap();
    let next = open_pubsub::<test_support::next::CommandNext>(&node, &inst).unwrap();
    let err = loop_ipc::service_speaks::<wire::Command>(&inst).unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(err, WireError::ContractMismatch { ours, .. } if ours == wire::CONTRACT_VERSION),
        "{text}"
    );
    assert!(text.contains("v4") && text.contains("v3"), "{text}");
    drop(next);
    let ours = open_pubsub::<wire::Command>(&node, &inst).unwrap();
    assert!(loop_ipc::service_speaks::<wire::Command>(&inst).unwrap());
    drop((ours, node));
    assert!(!instance_services_exist(&inst));
}
