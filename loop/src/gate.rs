//! The command gate: which [`JointCommand`]s may reach the drives.
//!
//! A command passes if, in this order:
//! 0. with a launch key ([`CommandGate::with_key`]), it carries the key's tag — anything else is
//!    foreign (another process of the same user), whatever its `seq`, stamps and torques;
//! 1. its `n_joints` equals the loop's joint count;
//! 2. every torque is finite — a NaN or ±inf anywhere rejects the WHOLE command (never
//!    `as i16`, which turns NaN into 0 silently);
//! 3. its `seq` is newer than the last accepted one (equal = duplicate, lower = old);
//! 4. it is fresh: it answers a state at most `command_max_age_cycles` states old (a loop
//!    that did not run for that long latches `LoopStalled` instead: its arm waited with it, or
//!    the cabinet's drives held their last torque and will trip their own watchdog);
//! 5. every |τ| ≤ the joint's torque limit (an over-limit command is rejected, not clamped).
//!
//! Joints are 0-based in the error values and 1-based in their messages (as users count them).
//!
//! Gaps in the accepted `seq` numbers are counted (a gap of k lost commands adds k). The per-cycle
//! slew limit is not a rejection: [`slew_limit`] moves the applied torque toward the accepted
//! target by at most `torque_slew_nm_per_cycle` per cycle.
//!
//! # Examples
//!
//! ```
//! use arm_loop::gate::{CommandGate, CommandRejectError};
//! use arm_interfaces::{ControlLaw, JointCommand};
//! let mut gate = CommandGate::new(&[50.0, 50.0], 2);
//! let mut cmd = JointCommand::zeroed(2, ControlLaw::Pd);
//! cmd.seq = 1;
//! cmd.state_seq = 10;
//! assert!(gate.check(&cmd, 10).is_ok());
//! cmd.seq = 2;
//! cmd.tau[0] = f64::NAN;
//! assert!(matches!(gate.check(&cmd, 11), Err(CommandRejectError::NotFinite { joint: 0 })));
//! ```

use arm_interfaces::{JointCommand, LaunchKey, MAX_JOINTS};

/// Why the gate rejected a command.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CommandRejectError {
    /// Not signed with the launch's key: not from the launched controller.
    #[error("foreign command seq {seq}: its tag is not the launch's")]
    Foreign {
        /// The seq it claims.
        seq: u64,
    },
    /// `n_joints` differs from the loop's joint count.
    #[error("command has {got} joints, the loop has {expected}")]
    WrongJointCount {
        /// Joints in the command.
        got: u32,
        /// Joints of the loop.
        expected: usize,
    },
    /// A torque is NaN or infinite; the whole command is refused.
    #[error("joint {}: torque is not finite", joint + 1)]
    NotFinite {
        /// 0-based joint.
        joint: usize,
    },
    /// The same `seq` as the last accepted command.
    #[error("duplicate command seq {seq}")]
    Duplicate {
        /// The seq.
        seq: u64,
    },
    /// A `seq` lower than the last accepted command's.
    #[error("old command seq {seq}, last accepted {last}")]
    Old {
        /// The seq.
        seq: u64,
        /// The last accepted seq.
        last: u64,
    },
    /// It answers a state too old (or one that was never published).
    #[error("stale command: answers state {state_seq}, current state {current}")]
    Stale {
        /// The state it answers.
        state_seq: u64,
        /// The loop's latest state.
        current: u64,
    },
    /// |τ| is over the axis's limit.
    #[error("joint {}: |{tau} N·m| is over the limit {limit} N·m", joint + 1)]
    OverLimit {
        /// 0-based joint.
        joint: usize,
        /// The commanded torque, N·m.
        tau: f64,
        /// The limit, N·m.
        limit: f64,
    },
}

/// Counters of the command stream, published in `JointState` and diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GateCounters {
    /// Commands accepted.
    pub accepted: u64,
    /// Commands rejected for any reason (duplicates included).
    pub rejected: u64,
    /// Of those, duplicates (same `seq` again).
    pub duplicates: u64,
    /// Of those, stale (answering an old state).
    pub stale: u64,
    /// Of those, non-finite.
    pub non_finite: u64,
    /// Of those, over a torque limit.
    pub over_limit: u64,
    /// Of those, foreign (not signed with the launch's key).
    pub foreign: u64,
    /// Commands lost between accepted ones (sum of `seq` gaps).
    pub sequence_gaps: u64,
}

/// The gate's memory: the last accepted `seq`, the limits and the counters.
#[derive(Debug, Clone)]
pub struct CommandGate {
    n: usize,
    tau_max: [f64; MAX_JOINTS],
    max_age: u64,
    key: Option<LaunchKey>,
    last_seq: Option<u64>,
    /// The counters so far.
    pub counters: GateCounters,
}

impl CommandGate {
    /// A gate for `tau_max.len()` axes with these torque limits (N·m) and freshness bound
    /// (cycles).
    pub fn new(tau_max: &[f64], max_age_cycles: u32) -> Self {
        let mut t = [0.0; MAX_JOINTS];
        t[..tau_max.len()].copy_from_slice(tau_max);
        CommandGate {
            n: tau_max.len(),
            tau_max: t,
            max_age: max_age_cycles as u64,
            key: None,
            last_seq: None,
            counters: GateCounters::default(),
        }
    }

    /// The gate accepts only commands signed with `key` (none: every command's tag is ignored,
    /// for a process started without a launch).
    pub fn with_key(mut self, key: Option<LaunchKey>) -> Self {
        self.key = key;
        self
    }

    /// The launch key commands must be signed with, if any (operator requests are checked
    /// against the same one).
    pub fn key(&self) -> Option<&LaunchKey> {
        self.key.as_ref()
    }

    /// The last accepted `seq`, if any.
    pub fn last_seq(&self) -> Option<u64> {
        self.last_seq
    }

    /// Checks `cmd` against the loop's latest published state `current_state_seq`; on
    /// success it becomes the last accepted command. Every outcome is counted.
    pub fn check(
        &mut self,
        cmd: &JointCommand,
        current_state_seq: u64,
    ) -> Result<(), CommandRejectError> {
        let r = self.evaluate(cmd, current_state_seq);
        match r {
            Ok(()) => {
                if let Some(last) = self.last_seq {
                    self.counters.sequence_gaps += cmd.seq - last - 1;
                }
                self.last_seq = Some(cmd.seq);
                self.counters.accepted += 1;
            }
            Err(e) => {
                self.counters.rejected += 1;
                match e {
                    CommandRejectError::Duplicate { .. } => self.counters.duplicates += 1,
                    CommandRejectError::Stale { .. } => self.counters.stale += 1,
                    CommandRejectError::NotFinite { .. } => self.counters.non_finite += 1,
                    CommandRejectError::OverLimit { .. } => self.counters.over_limit += 1,
                    CommandRejectError::Foreign { .. } => self.counters.foreign += 1,
                    _ => {}
                }
            }
        }
        r
    }

    fn evaluate(&self, cmd: &JointCommand, current: u64) -> Result<(), CommandRejectError> {
        if self.key.is_some_and(|k| !k.verify_command(cmd)) {
            return Err(CommandRejectError::Foreign { seq: cmd.seq });
        }
        if cmd.n_joints as usize != self.n {
            return Err(CommandRejectError::WrongJointCount {
                got: cmd.n_joints,
                expected: self.n,
            });
        }
        if let Some(joint) = cmd.tau[..self.n].iter().position(|t| !t.is_finite()) {
            return Err(CommandRejectError::NotFinite { joint });
        }
        if let Some(last) = self.last_seq {
            if cmd.seq == last {
                return Err(CommandRejectError::Duplicate { seq: cmd.seq });
            }
            if cmd.seq < last {
                return Err(CommandRejectError::Old { seq: cmd.seq, last });
            }
        }
        if cmd.state_seq > current || current - cmd.state_seq > self.max_age {
            return Err(CommandRejectError::Stale {
                state_seq: cmd.state_seq,
                current,
            });
        }
        for j in 0..self.n {
            if cmd.tau[j].abs() > self.tau_max[j] {
                return Err(CommandRejectError::OverLimit {
                    joint: j,
                    tau: cmd.tau[j],
                    limit: self.tau_max[j],
                });
            }
        }
        Ok(())
    }
}

/// Moves `applied` toward `target` by at most `max_step[j]` per joint (N·m per cycle); returns
/// the joints it limited (bit j).
pub fn slew_limit(applied: &mut [f64], target: &[f64], max_step: &[f64]) -> u32 {
    let mut limited = 0;
    for j in 0..applied.len() {
        let d = target[j] - applied[j];
        let s = max_step[j];
        if d > s {
            applied[j] += s;
            limited |= 1 << j;
        } else if d < -s {
            applied[j] -= s;
            limited |= 1 << j;
        } else {
            applied[j] = target[j];
        }
    }
    limited
}

#[cfg(test)]
mod tests {
    use super::*;
    use arm_interfaces::ControlLaw;

    fn cmd(seq: u64, state_seq: u64, tau: [f64; 2]) -> JointCommand {
        let mut c = JointCommand::zeroed(2, ControlLaw::Pd);
        c.seq = seq;
        c.state_seq = state_seq;
        c.tau[..2].copy_from_slice(&tau);
        c
    }

    #[test]
    fn a_finite_fresh_newer_command_within_limits_passes() {
        let mut sut = CommandGate::new(&[10.0, 5.0], 2);
        assert_eq!(sut.check(&cmd(1, 5, [9.9, -5.0]), 5), Ok(()));
        assert_eq!(sut.last_seq(), Some(1));
        assert_eq!(sut.counters.accepted, 1);
    }

    #[test]
    fn nan_or_inf_anywhere_rejects_the_whole_command() {
        let mut sut = CommandGate::new(&[10.0, 5.0], 2);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(
                sut.check(&cmd(1, 5, [1.0, bad]), 5),
                Err(CommandRejectError::NotFinite { joint: 1 })
            );
        }
        assert_eq!(
            sut.last_seq(),
            None,
            "a rejected command is never the last accepted"
        );
        assert_eq!(sut.counters.non_finite, 3);
        assert_eq!(sut.counters.rejected, 3);
    }

    #[test]
    fn an_over_limit_torque_is_rejected_not_clamped() {
        let mut sut = CommandGate::new(&[10.0, 5.0], 2);
        assert!(matches!(
            sut.check(&cmd(1, 5, [1.0, -5.01]), 5),
            Err(CommandRejectError::OverLimit { joint: 1, .. })
        ));
        assert_eq!(sut.counters.over_limit, 1);
    }

    #[test]
    fn duplicates_and_old_commands_are_rejected_and_counted() {
        let mut sut = CommandGate::new(&[10.0, 5.0], 2);
        sut.check(&cmd(7, 5, [0.0; 2]), 5).unwrap();
        assert_eq!(
            sut.check(&cmd(7, 5, [0.0; 2]), 5),
            Err(CommandRejectError::Duplicate { seq: 7 })
        );
        assert!(matches!(
            sut.check(&cmd(6, 5, [0.0; 2]), 5),
            Err(CommandRejectError::Old { .. })
        ));
        assert_eq!(sut.counters.duplicates, 1);
        assert_eq!(sut.counters.rejected, 2);
    }

    #[test]
    fn a_command_answering_an_old_or_future_state_is_stale() {
        let mut sut = CommandGate::new(&[10.0, 5.0], 2);
        assert!(
            sut.check(&cmd(1, 8, [0.0; 2]), 10).is_ok(),
            "age 2 is fresh"
        );
        assert!(matches!(
            sut.check(&cmd(2, 7, [0.0; 2]), 10),
            Err(CommandRejectError::Stale { .. })
        ));
        assert!(matches!(
            sut.check(&cmd(3, 11, [0.0; 2]), 10),
            Err(CommandRejectError::Stale { .. })
        ));
        assert_eq!(sut.counters.stale, 2);
    }

    #[test]
    fn gaps_in_accepted_sequence_numbers_are_counted() {
        let mut sut = CommandGate::new(&[10.0, 5.0], 2);
        sut.check(&cmd(1, 1, [0.0; 2]), 1).unwrap();
        sut.check(&cmd(2, 2, [0.0; 2]), 2).unwrap();
        sut.check(&cmd(5, 3, [0.0; 2]), 3).unwrap(); // 3 and 4 lost
        sut.check(&cmd(6, 4, [0.0; 2]), 4).unwrap();
        sut.check(&cmd(10, 5, [0.0; 2]), 5).unwrap(); // 7, 8, 9 lost
        assert_eq!(sut.counters.sequence_gaps, 5);
    }

    #[test]
    fn with_a_key_only_signed_commands_pass_and_a_foreign_stream_moves_nothing() {
        let key = LaunchKey::from_bytes([9; 16]);
        let mut sut = CommandGate::new(&[10.0, 5.0], 2).with_key(Some(key));
        let mut own = cmd(1, 5, [1.0, 1.0]);
        key.sign_command(&mut own);
        assert_eq!(sut.check(&own, 5), Ok(()));
        // A valid-looking stream that jumps seq ahead, unsigned or under another key: every
        // one refused, and the launched controller's next command is not "old".
        let other = LaunchKey::from_bytes([8; 16]);
        for (i, seq) in [1_000u64, 1_001, 1_002].into_iter().enumerate() {
            let mut forged = cmd(seq, 5, [2.0, 2.0]);
            if i == 1 {
                other.sign_command(&mut forged);
            }
            assert_eq!(
                sut.check(&forged, 5),
                Err(CommandRejectError::Foreign { seq })
            );
        }
        assert_eq!(sut.counters.foreign, 3);
        assert_eq!(sut.last_seq(), Some(1));
        let mut next = cmd(2, 6, [1.0, 1.0]);
        key.sign_command(&mut next);
        assert_eq!(sut.check(&next, 6), Ok(()));
        // Without a key, tags are not looked at.
        let mut open = CommandGate::new(&[10.0, 5.0], 2);
        assert_eq!(open.check(&cmd(1, 5, [1.0, 1.0]), 5), Ok(()));
    }

    #[test]
    fn a_command_with_the_wrong_joint_count_is_rejected() {
        let mut sut = CommandGate::new(&[10.0, 5.0, 5.0], 2);
        assert!(matches!(
            sut.check(&cmd(1, 1, [0.0; 2]), 1),
            Err(CommandRejectError::WrongJointCount {
                got: 2,
                expected: 3
            })
        ));
    }

    #[test]
    fn slew_limit_moves_at_most_one_step_per_cycle() {
        let mut applied = [0.0, 0.0];
        assert_eq!(slew_limit(&mut applied, &[10.0, -1.0], &[3.0, 3.0]), 0b01);
        assert_eq!(applied, [3.0, -1.0]);
        assert_eq!(slew_limit(&mut applied, &[10.0, -10.0], &[3.0, 3.0]), 0b11);
        assert_eq!(applied, [6.0, -4.0]);
        slew_limit(&mut applied, &[10.0, -4.0], &[3.0, 3.0]);
        assert_eq!(slew_limit(&mut applied, &[10.0, -4.0], &[3.0, 3.0]), 0);
        assert_eq!(applied, [10.0, -4.0]);
    }
}
