//! The CiA 402 drive state machine: statusword decoding, controlword commands and the
//! drive-side transition table.
//!
//! Both sides of the bus use this module: the bridge decodes each drive's statusword with
//! [`State::from_statusword`] and sends [`Command::controlword`]s; the emulated drive
//! ([`crate::drive::DriveModel`]) advances with [`next_state`] and reports
//! [`State::statusword`].
//!
//! Statusword (mask → value), CiA 402 / IEC 61800-7-201:
//!
//! | state | mask | value |
//! |---|---|---|
//! | not ready to switch on | 0x4F | 0x00 |
//! | switch-on disabled | 0x4F | 0x40 |
//! | ready to switch on | 0x6F | 0x21 |
//! | switched on | 0x6F | 0x23 |
//! | operation enabled | 0x6F | 0x27 |
//! | quick stop active | 0x6F | 0x07 |
//! | fault reaction active | 0x4F | 0x0F |
//! | fault | 0x4F | 0x08 |
//!
//! Controlword: shutdown 0x06, switch on 0x07, enable operation 0x0F, disable voltage 0x00,
//! quick stop 0x02, fault reset = the RISING edge of bit 7 (a level held high does nothing more).
//!
//! # Examples
//!
//! ```
//! use arm_bridge::cia402::{next_state, Command, State};
//! let s = State::from_statusword(0x0240).unwrap();
//! assert_eq!(s, State::SwitchOnDisabled);
//! let cw = Command::Shutdown.controlword();
//! assert_eq!(next_state(s, cw, 0, false), State::ReadyToSwitchOn);
//! ```

/// A CiA 402 drive state (the power state machine of IEC 61800-7-201).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// Initialising; no power.
    NotReadyToSwitchOn,
    /// Initialised; high voltage may be off; brake engaged.
    SwitchOnDisabled,
    /// High voltage may be on; no torque; brake engaged.
    ReadyToSwitchOn,
    /// Power stage on; no torque; brake engaged.
    SwitchedOn,
    /// Torque applied from the target; brake released.
    OperationEnabled,
    /// Stopping by the quick stop function; torque applied by the drive.
    QuickStopActive,
    /// A fault occurred; the drive executes its fault reaction (0x605E).
    FaultReactionActive,
    /// Faulted; power stage off; brake engaged. Left only by a fault reset.
    Fault,
}

impl State {
    /// Decodes a statusword per the mask table of the module doc; `None` if no row matches.
    pub fn from_statusword(sw: u16) -> Option<State> {
        use State::*;
        Some(match (sw & 0x4F, sw & 0x6F) {
            (0x00, _) => NotReadyToSwitchOn,
            (0x40, _) => SwitchOnDisabled,
            (0x0F, _) => FaultReactionActive,
            (0x08, _) => Fault,
            (_, 0x21) => ReadyToSwitchOn,
            (_, 0x23) => SwitchedOn,
            (_, 0x27) => OperationEnabled,
            (_, 0x07) => QuickStopActive,
            _ => return None,
        })
    }

    /// The canonical statusword of the state (bits 0–3, 5, 6), plus bit 4 "voltage enabled"
    /// when the power stage is on. Other bits (remote, warning, …) are the drive's to add.
    pub fn statusword(self) -> u16 {
        use State::*;
        match self {
            NotReadyToSwitchOn => 0x0000,
            SwitchOnDisabled => 0x0040,
            ReadyToSwitchOn => 0x0031,
            SwitchedOn => 0x0033,
            OperationEnabled => 0x0037,
            QuickStopActive => 0x0017,
            FaultReactionActive => 0x001F,
            Fault => 0x0008,
        }
    }

    /// True if the drive applies torque (operation enabled or quick stop active); the holding
    /// brake is released only then.
    pub fn is_powered(self) -> bool {
        matches!(self, State::OperationEnabled | State::QuickStopActive)
    }

    /// True in fault reaction active or fault.
    pub fn is_fault(self) -> bool {
        matches!(self, State::FaultReactionActive | State::Fault)
    }

    /// Lower-case name for logs.
    pub fn name(self) -> &'static str {
        use State::*;
        match self {
            NotReadyToSwitchOn => "not-ready-to-switch-on",
            SwitchOnDisabled => "switch-on-disabled",
            ReadyToSwitchOn => "ready-to-switch-on",
            SwitchedOn => "switched-on",
            OperationEnabled => "operation-enabled",
            QuickStopActive => "quick-stop-active",
            FaultReactionActive => "fault-reaction-active",
            Fault => "fault",
        }
    }
}

/// A controlword command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// 0x06: to ready to switch on.
    Shutdown,
    /// 0x07: to switched on (also "disable operation" from operation enabled).
    SwitchOn,
    /// 0x0F: to operation enabled.
    EnableOperation,
    /// 0x00: to switch-on disabled.
    DisableVoltage,
    /// 0x02: quick stop (from operation enabled to quick stop active).
    QuickStop,
    /// 0x80: fault reset; acts on the rising edge of bit 7 only. Send [`Command::DisableVoltage`]
    /// for at least one cycle before it so the edge exists.
    FaultReset,
}

/// Bit 7 of the controlword: fault reset (edge-triggered).
pub const CW_FAULT_RESET: u16 = 0x0080;

impl Command {
    /// The controlword value.
    pub fn controlword(self) -> u16 {
        match self {
            Command::Shutdown => 0x0006,
            Command::SwitchOn => 0x0007,
            Command::EnableOperation => 0x000F,
            Command::DisableVoltage => 0x0000,
            Command::QuickStop => 0x0002,
            Command::FaultReset => CW_FAULT_RESET,
        }
    }
}

/// What a controlword asks for, decoded by the standard's bit patterns (bit 7 excluded: its
/// edge is handled separately by [`next_state`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Decoded {
    Shutdown,
    SwitchOn,
    EnableOperation,
    DisableVoltage,
    QuickStop,
}

fn decode(cw: u16) -> Decoded {
    if cw & 0x02 == 0 {
        Decoded::DisableVoltage // xxxx xx0x
    } else if cw & 0x06 == 0x02 {
        Decoded::QuickStop // xxxx x01x
    } else if cw & 0x07 == 0x06 {
        Decoded::Shutdown // xxxx x110
    } else if cw & 0x0F == 0x07 {
        Decoded::SwitchOn // xxxx 0111
    } else {
        Decoded::EnableOperation // xxxx 1111
    }
}

/// The drive-side transition table: the next state from `state` given this cycle's controlword
/// `cw`, the previous cycle's `prev_cw` (for the fault-reset edge) and whether the drive's own
/// automatic transition is due (`auto_done`: initialisation finished in not ready to switch on,
/// the fault reaction finished, or the quick stop finished with option code 1–3 → switch-on
/// disabled). Faults are entered by the drive itself ([`State::FaultReactionActive`]), not here.
///
/// Transition numbers as in the standard: 2 (shutdown), 3 (switch on), 4 (enable operation),
/// 5 (disable operation), 6 and 8 (shutdown), 7, 9, 10, 12 (disable voltage / quick stop),
/// 11 (quick stop), 14 (fault reaction done), 15 (fault reset, rising edge of bit 7).
pub fn next_state(state: State, cw: u16, prev_cw: u16, auto_done: bool) -> State {
    use State::*;
    let fault_reset_edge = cw & CW_FAULT_RESET != 0 && prev_cw & CW_FAULT_RESET == 0;
    if cw & CW_FAULT_RESET != 0 {
        // Bit 7 set: only the fault reset edge counts; other commands wait for bit 7 to drop.
        return if state == Fault && fault_reset_edge {
            SwitchOnDisabled // 15
        } else if state == FaultReactionActive && auto_done {
            Fault
        } else if state == NotReadyToSwitchOn && auto_done {
            SwitchOnDisabled
        } else {
            state
        };
    }
    let c = decode(cw);
    match state {
        NotReadyToSwitchOn => {
            if auto_done {
                SwitchOnDisabled // 1
            } else {
                state
            }
        }
        SwitchOnDisabled => match c {
            Decoded::Shutdown => ReadyToSwitchOn, // 2
            _ => state,
        },
        ReadyToSwitchOn => match c {
            Decoded::SwitchOn => SwitchedOn, // 3
            Decoded::DisableVoltage | Decoded::QuickStop => SwitchOnDisabled, // 7
            _ => state,
        },
        SwitchedOn => match c {
            Decoded::EnableOperation => OperationEnabled, // 4
            Decoded::Shutdown => ReadyToSwitchOn,         // 6
            Decoded::DisableVoltage | Decoded::QuickStop => SwitchOnDisabled, // 10
            Decoded::SwitchOn => state,
        },
        OperationEnabled => match c {
            Decoded::SwitchOn => SwitchedOn,             // 5
            Decoded::Shutdown => ReadyToSwitchOn,        // 8
            Decoded::DisableVoltage => SwitchOnDisabled, // 9
            Decoded::QuickStop => QuickStopActive,       // 11
            Decoded::EnableOperation => state,
        },
        QuickStopActive => match c {
            Decoded::DisableVoltage => SwitchOnDisabled, // 12
            _ if auto_done => SwitchOnDisabled,          // 12 (quick stop completed)
            _ => state,
        },
        FaultReactionActive => {
            if auto_done {
                Fault // 14
            } else {
                state
            }
        }
        Fault => state, // 15 needs the edge, handled above
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use State::*;

    const ALL: [State; 8] = [
        NotReadyToSwitchOn,
        SwitchOnDisabled,
        ReadyToSwitchOn,
        SwitchedOn,
        OperationEnabled,
        QuickStopActive,
        FaultReactionActive,
        Fault,
    ];

    #[test]
    fn every_state_round_trips_through_its_statusword() {
        for s in ALL {
            assert_eq!(State::from_statusword(s.statusword()), Some(s), "{s:?}");
            // Extra bits (remote 0x200, warning 0x80, target reached 0x400) do not change it.
            assert_eq!(State::from_statusword(s.statusword() | 0x0680), Some(s));
        }
    }

    #[test]
    fn statusword_table_values_decode_as_the_standard_says() {
        assert_eq!(State::from_statusword(0x0000), Some(NotReadyToSwitchOn));
        assert_eq!(State::from_statusword(0x0040), Some(SwitchOnDisabled));
        assert_eq!(State::from_statusword(0x0021), Some(ReadyToSwitchOn));
        assert_eq!(State::from_statusword(0x0023), Some(SwitchedOn));
        assert_eq!(State::from_statusword(0x0027), Some(OperationEnabled));
        assert_eq!(State::from_statusword(0x0007), Some(QuickStopActive));
        assert_eq!(State::from_statusword(0x000F), Some(FaultReactionActive));
        assert_eq!(State::from_statusword(0x0008), Some(Fault));
        // Bit 5 (quick stop) clear with switched-on bits: that is quick stop active only for
        // operation enabled; 0x03 matches no row.
        assert_eq!(State::from_statusword(0x0003), None);
    }

    #[test]
    fn controlword_values_match_the_standard() {
        assert_eq!(Command::Shutdown.controlword(), 0x06);
        assert_eq!(Command::SwitchOn.controlword(), 0x07);
        assert_eq!(Command::EnableOperation.controlword(), 0x0F);
        assert_eq!(Command::DisableVoltage.controlword(), 0x00);
        assert_eq!(Command::QuickStop.controlword(), 0x02);
        assert_eq!(Command::FaultReset.controlword(), 0x80);
    }

    fn step(s: State, c: Command) -> State {
        next_state(s, c.controlword(), 0, false)
    }

    #[test]
    fn transitions_1_and_14_are_automatic() {
        assert_eq!(
            next_state(NotReadyToSwitchOn, 0, 0, false),
            NotReadyToSwitchOn
        );
        assert_eq!(next_state(NotReadyToSwitchOn, 0, 0, true), SwitchOnDisabled);
        assert_eq!(
            next_state(FaultReactionActive, 0, 0, false),
            FaultReactionActive
        );
        assert_eq!(next_state(FaultReactionActive, 0x0F, 0, true), Fault);
    }

    #[test]
    fn transition_2_shutdown_from_switch_on_disabled() {
        assert_eq!(step(SwitchOnDisabled, Command::Shutdown), ReadyToSwitchOn);
        assert_eq!(step(SwitchOnDisabled, Command::SwitchOn), SwitchOnDisabled);
        assert_eq!(
            step(SwitchOnDisabled, Command::EnableOperation),
            SwitchOnDisabled
        );
    }

    #[test]
    fn transitions_3_and_7_from_ready_to_switch_on() {
        assert_eq!(step(ReadyToSwitchOn, Command::SwitchOn), SwitchedOn);
        assert_eq!(
            step(ReadyToSwitchOn, Command::DisableVoltage),
            SwitchOnDisabled
        );
        assert_eq!(step(ReadyToSwitchOn, Command::QuickStop), SwitchOnDisabled);
        assert_eq!(step(ReadyToSwitchOn, Command::Shutdown), ReadyToSwitchOn);
    }

    #[test]
    fn transitions_4_6_and_10_from_switched_on() {
        assert_eq!(step(SwitchedOn, Command::EnableOperation), OperationEnabled);
        assert_eq!(step(SwitchedOn, Command::Shutdown), ReadyToSwitchOn);
        assert_eq!(step(SwitchedOn, Command::DisableVoltage), SwitchOnDisabled);
        assert_eq!(step(SwitchedOn, Command::QuickStop), SwitchOnDisabled);
        assert_eq!(step(SwitchedOn, Command::SwitchOn), SwitchedOn);
    }

    #[test]
    fn transitions_5_8_9_and_11_from_operation_enabled() {
        assert_eq!(step(OperationEnabled, Command::SwitchOn), SwitchedOn);
        assert_eq!(step(OperationEnabled, Command::Shutdown), ReadyToSwitchOn);
        assert_eq!(
            step(OperationEnabled, Command::DisableVoltage),
            SwitchOnDisabled
        );
        assert_eq!(step(OperationEnabled, Command::QuickStop), QuickStopActive);
        assert_eq!(
            step(OperationEnabled, Command::EnableOperation),
            OperationEnabled
        );
    }

    #[test]
    fn transition_12_from_quick_stop_on_disable_or_completion() {
        assert_eq!(step(QuickStopActive, Command::QuickStop), QuickStopActive);
        assert_eq!(
            step(QuickStopActive, Command::DisableVoltage),
            SwitchOnDisabled
        );
        assert_eq!(
            next_state(
                QuickStopActive,
                Command::QuickStop.controlword(),
                0x02,
                true
            ),
            SwitchOnDisabled
        );
    }

    #[test]
    fn transition_15_fault_reset_acts_on_the_rising_edge_of_bit_7_only() {
        // Held low: nothing.
        assert_eq!(next_state(Fault, 0x00, 0x00, false), Fault);
        // Rising edge: reset.
        assert_eq!(next_state(Fault, 0x80, 0x00, false), SwitchOnDisabled);
        // Held high (no edge): nothing, even if the fault came back while it was high.
        assert_eq!(next_state(Fault, 0x80, 0x80, false), Fault);
        // Edge together with other bits still resets.
        assert_eq!(next_state(Fault, 0x86, 0x06, false), SwitchOnDisabled);
        // Other commands never leave fault.
        for c in [
            Command::Shutdown,
            Command::SwitchOn,
            Command::EnableOperation,
            Command::QuickStop,
            Command::DisableVoltage,
        ] {
            assert_eq!(step(Fault, c), Fault, "{c:?}");
        }
    }

    #[test]
    fn bit_7_high_outside_fault_blocks_other_commands() {
        assert_eq!(
            next_state(SwitchOnDisabled, 0x86, 0x00, false),
            SwitchOnDisabled
        );
    }
}
