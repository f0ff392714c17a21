//! The view service at the far desk, without the tunnel: a mirror of the service
//! created from a machine's iceoryx2 defaults, as iceoryx2's link tunnel creates it,
//! refuses our reader under iceoryx2's own defaults (a subscriber buffer of 2) and takes
//! it under the config the repository ships (`launch/desk/iceoryx2.toml`). Each case
//! runs in an iceoryx2 domain of its own (a `global.prefix` of this test), as the far
//! machine is one.

use std::path::Path;

use crate::{open_view_reader, Ipc, VIEW_BUFFER};
use iceoryx2::prelude::*;
use wire::{Message, ViewFrame};

/// iceoryx2's config of the far desk as shipped.
fn shipped() -> Config {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../launch/desk/iceoryx2.toml");
    let path = path
        .canonicalize()
        .expect("launch/desk/iceoryx2.toml exists");
    let file = FilePath::new(path.to_str().unwrap().as_bytes()).unwrap();
    Config::from_file(&file).expect("the shipped config reads")
}

/// `cfg` in a domain of this test's own; the instance names keep runs apart.
fn in_own_domain(mut cfg: Config, tag: &str) -> Config {
    cfg.global.prefix = FileName::new(domain_prefix(tag).as_bytes()).unwrap();
    cfg
}

fn domain_prefix(tag: &str) -> String {
    format!("iox2test_{tag}_")
}

/// iceoryx2 keeps one small `.global_mgmt` file per domain in /dev/shm (its domain's
/// counter), and leaves it when the last node goes, as it does for the default domain.
/// A test's own domain is the test's to remove: dropped after every node of it, this
/// removes the files of the domains `tags` name, so that the test leaves nothing behind
/// (each tag is this test's alone).
struct OwnDomains(&'static [&'static str]);

impl Drop for OwnDomains {
    fn drop(&mut self) {
        let Ok(dir) = std::fs::read_dir("/dev/shm") else {
            return;
        };
        for entry in dir.flatten() {
            let name = entry.file_name();
            let name = name.to_string_lossy();
            let ours = self
                .0
                .iter()
                .any(|tag| name.starts_with(&domain_prefix(tag)));
            if ours && name.ends_with(".global_mgmt") {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

/// Mirrors the view service of `inst` with `cfg`'s defaults (no QoS of ours, as the
/// tunnel's mirror), then opens our reader on it; whether the reader opened.
fn reader_opens_on_a_mirror(cfg: &Config, inst: &wire::Instance) -> bool {
    let node = NodeBuilder::new()
        .config(cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .unwrap();
    let name: ServiceName = inst
        .service_name(ViewFrame::TOPIC)
        .as_str()
        .try_into()
        .unwrap();
    let mirror = node
        .service_builder(&name)
        .publish_subscribe::<ViewFrame>()
        .open_or_create()
        .unwrap();
    let opened = open_view_reader(&node, inst).is_ok();
    drop(mirror);
    opened
}

#[test]
fn the_shipped_far_desk_config_lets_a_reader_open_the_tunnels_mirror() {
    let cfg = shipped();
    assert!(
        cfg.defaults.publish_subscribe.subscriber_max_buffer_size >= VIEW_BUFFER,
        "the far desk's default buffer must hold the view's {VIEW_BUFFER} frames"
    );
    // Nothing else differs from iceoryx2's defaults: the file changes only what it says.
    let mut plain = Config::default();
    plain.defaults.publish_subscribe.subscriber_max_buffer_size =
        cfg.defaults.publish_subscribe.subscriber_max_buffer_size;
    assert_eq!(cfg, plain);

    // Declared before the nodes, dropped after them (and on a failed assertion too).
    let _domains = OwnDomains(&["defaults", "fardesk"]);
    let inst = test_support::unique_instance("far");
    assert!(
        !reader_opens_on_a_mirror(&in_own_domain(Config::default(), "defaults"), &inst),
        "iceoryx2's defaults (a buffer of 2) should refuse a reader of {VIEW_BUFFER} frames"
    );
    assert!(
        reader_opens_on_a_mirror(&in_own_domain(cfg, "fardesk"), &inst),
        "the shipped config should take it"
    );
}
