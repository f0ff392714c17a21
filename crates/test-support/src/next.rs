//! The loop's messages as the next contract version (`…/v{NEXT_VERSION}/…`) would name
//! them, with the same layout: a node of this contract must refuse them, naming both
//! versions.

use iceoryx2::prelude::ZeroCopySend;
use wire::{Message, Topic};

/// The contract version these types claim: the one after [`wire::CONTRACT_VERSION`].
pub const NEXT_VERSION: u32 = wire::CONTRACT_VERSION + 1;

/// `PositionSample`'s layout under the next version's type name.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("hdd-dual-stage/wire/v4/PositionSample")]
pub struct PositionSampleNext {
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
    /// As `PositionSample::safe_state`.
    pub safe_state: u32,
    /// As `PositionSample::plant_run_id`.
    pub plant_run_id: u64,
    /// As `PositionSample::delay_periods`.
    pub delay_periods: u32,
    /// As `PositionSample::reserved`.
    pub reserved: u32,
}

impl Message for PositionSampleNext {
    const TOPIC: Topic = Topic::Sample;
    const TYPE_NAME: &'static str = "hdd-dual-stage/wire/v4/PositionSample";
    const DOC: &'static str = <wire::PositionSample as Message>::DOC;
    const FIELDS: &'static [wire::layout::Field] = <wire::PositionSample as Message>::FIELDS;
}

/// `Command`'s layout under the next version's type name.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("hdd-dual-stage/wire/v4/Command")]
pub struct CommandNext {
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
    /// As `Command::flags`.
    pub flags: u32,
    /// As `Command::reserved`.
    pub reserved: u32,
}

impl Message for CommandNext {
    const TOPIC: Topic = Topic::Command;
    const TYPE_NAME: &'static str = "hdd-dual-stage/wire/v4/Command";
    const DOC: &'static str = <wire::Command as Message>::DOC;
    const FIELDS: &'static [wire::layout::Field] = <wire::Command as Message>::FIELDS;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_next_types_have_this_contracts_layouts_and_the_next_version() {
        assert_eq!(
            core::mem::size_of::<PositionSampleNext>(),
            core::mem::size_of::<wire::PositionSample>()
        );
        assert_eq!(
            core::mem::size_of::<CommandNext>(),
            core::mem::size_of::<wire::Command>()
        );
        for name in [PositionSampleNext::TYPE_NAME, CommandNext::TYPE_NAME] {
            assert_eq!(wire::names::contract_version_of(name), Some(NEXT_VERSION));
        }
        // SAFETY: type_name only returns the string set by the derive.
        let name = unsafe { <PositionSampleNext as ZeroCopySend>::type_name() };
        assert_eq!(name, PositionSampleNext::TYPE_NAME);
    }
}
