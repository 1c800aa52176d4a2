//! End-to-end tests: the real `arm` supervisor starting the real service binaries over iceoryx2.
//!
//! Each test has its own domain and temporary directory (`arm_tests::World`), so they run in
//! parallel; nothing here asserts a duration.

mod bad_input;
mod cabinet_readback;
mod determinism;
mod doctor;
mod fault_rows;
mod faults;
mod fuzz;
mod fuzz_args;
mod launch;
mod stop;
mod veth;
