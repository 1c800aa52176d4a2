//! Every recorded message encodes to CDR and decodes back to the same value, whatever its
//! contents; a damaged payload is refused, never misread.

mod common;

use arm_recording::{DecodeError, Recordable};
use common::*;
use proptest::prelude::*;

fn round_trip<T: Recordable + PartialEq + std::fmt::Debug>(msg: &T) -> Result<(), TestCaseError> {
    let mut buf = Vec::new();
    msg.encode(&mut buf);
    prop_assert_eq!(&T::decode(&buf).unwrap(), msg);
    // Every strict prefix is refused (a message cut by a crash is never misread).
    for cut in [0, 3, 4, buf.len() / 2, buf.len() - 1] {
        prop_assert!(
            T::decode(&buf[..cut]).is_err(),
            "prefix {} of {}",
            cut,
            buf.len()
        );
    }
    Ok(())
}

proptest! {
    #[test]
    fn joint_states_survive_cdr(m in joint_state()) { round_trip(&m)?; }
    #[test]
    fn joint_commands_survive_cdr(m in joint_command()) { round_trip(&m)?; }
    #[test]
    fn trajectories_survive_cdr(m in trajectory()) { round_trip(&m)?; }
    #[test]
    fn planner_status_survives_cdr(m in planner_status()) { round_trip(&m)?; }
    #[test]
    fn diagnostics_survive_cdr(m in diagnostics()) { round_trip(&m)?; }
    #[test]
    fn operator_requests_survive_cdr(m in operator_request()) { round_trip(&m)?; }
}

#[test]
fn special_floats_survive_bit_for_bit() {
    let mut s = fixture_state(0);
    let specials = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        -0.0,
        f64::from_bits(0x7ff8_dead_beef_0001),
    ];
    s.q[..3].copy_from_slice(&specials[..3]);
    s.qd[0] = specials[3];
    let mut buf = Vec::new();
    s.encode(&mut buf);
    let back = arm_interfaces::JointState::decode(&buf).unwrap();
    let bits = |a: &[f64]| a.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&back.q), bits(&s.q));
    assert_eq!(bits(&back.qd), bits(&s.qd));
}

#[test]
fn a_joint_count_over_the_capacity_is_refused() {
    let s = fixture_state(1);
    let mut buf = Vec::new();
    s.encode(&mut buf);
    // n_joints is at offset 4 + 24 (after three u64); q's length follows the four u32s.
    let q_len = 4 + 24 + 16;
    buf[q_len..q_len + 4].copy_from_slice(&9u32.to_le_bytes());
    let e = arm_interfaces::JointState::decode(&buf).unwrap_err();
    assert!(
        matches!(
            e,
            DecodeError::TooLong {
                field: "q",
                len: 9,
                capacity: 7
            }
        ),
        "{e}"
    );
}

#[test]
fn trailing_bytes_mean_the_schema_does_not_match() {
    let mut buf = Vec::new();
    fixture_operator().encode(&mut buf);
    buf.extend_from_slice(&[1, 2, 3, 4, 5, 6, 7, 8]);
    let e = arm_interfaces::OperatorRequest::decode(&buf).unwrap_err();
    assert_eq!(e, DecodeError::Trailing(8));
}
