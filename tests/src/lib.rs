//! End-to-end tests of the hardware-in-the-loop setup; see `tests/`.
