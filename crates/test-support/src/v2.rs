//! The loop's messages as the next contract version (`…/v2/…`) would name them, with
//! the same layout: a node of this contract must refuse them, naming both versions.

use iceoryx2::prelude::ZeroCopySend;
use wire::{Message, Topic};

/// `PositionSample`'s layout under a v2 type name.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("hdd-dual-stage/wire/v2/PositionSample")]
pub struct PositionSampleV2 {
    /// As `PositionSample::seq`.
    pub seq: u64,
    /// As `PositionSample::t_s`.
    pub t_s: f64,
    /// As `PositionSample::y_meas_um`.
    pub y_meas_um: f64,
    /// As `PositionSample::published_ns`.
    pub published_ns: u64,
    /// As `PositionSample::ts_ns`.
    pub ts_ns: u32,
    /// As `PositionSample::td_ns`.
    pub td_ns: u32,
    /// As `PositionSample::flags`.
    pub flags: u32,
    /// As `PositionSample::reserved`.
    pub reserved: u32,
}

impl Message for PositionSampleV2 {
    const TOPIC: Topic = Topic::Sample;
    const TYPE_NAME: &'static str = "hdd-dual-stage/wire/v2/PositionSample";
}

/// `Command`'s layout under a v2 type name.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("hdd-dual-stage/wire/v2/Command")]
pub struct CommandV2 {
    /// As `Command::seq`.
    pub seq: u64,
    /// As `Command::u_vcm_v`.
    pub u_vcm_v: f64,
    /// As `Command::u_pzt_v`.
    pub u_pzt_v: f64,
    /// As `Command::received_ns`.
    pub received_ns: u64,
    /// As `Command::sent_ns`.
    pub sent_ns: u64,
    /// As `Command::skipped_total`.
    pub skipped_total: u64,
}

impl Message for CommandV2 {
    const TOPIC: Topic = Topic::Command;
    const TYPE_NAME: &'static str = "hdd-dual-stage/wire/v2/Command";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_v2_types_have_the_v1_layouts_and_another_version() {
        assert_eq!(
            core::mem::size_of::<PositionSampleV2>(),
            core::mem::size_of::<wire::PositionSample>()
        );
        assert_eq!(
            core::mem::size_of::<CommandV2>(),
            core::mem::size_of::<wire::Command>()
        );
        // SAFETY: type_name only returns the string set by the derive.
        let name = unsafe { <PositionSampleV2 as ZeroCopySend>::type_name() };
        assert_eq!(name, PositionSampleV2::TYPE_NAME);
        assert_eq!(wire::names::contract_version_of(name), Some(2));
    }
}
