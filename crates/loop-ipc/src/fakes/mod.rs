//! The peers of the contract for the nodes' tests (feature `fakes`): a servo answering
//! samples as a test tells it ([`FakeServo`]), and a plant publishing samples and reading
//! commands ([`FakePlant`]), so that the plant's tests need no controller and the servo's
//! no drive model. Each opens the same port type as the node it stands for.

pub mod plant;
pub mod servo;

pub use plant::FakePlant;
pub use servo::{Answer, FakeServo, ServoLog};
