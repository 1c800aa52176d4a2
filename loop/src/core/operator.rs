//! Operator requests, the latch and the stop sequence of a [`LoopCore`]: enable, disable,
//! reset, e-stop, a stop request (SIGTERM) and a lost lockstep peer.

use super::{Latch, LoopCore, OperatorRequestError, Phase, WatchdogStage};
use crate::hardware::{Hardware, Power};
use arm_interfaces::{FaultCode, OperatorCommand, OperatorRequest, MAX_JOINTS};

impl<H: Hardware> LoopCore<H> {
    /// Handles a received operator request: with a launch key, enable, reset and e-stop
    /// release must carry its tag ([`OperatorRequestError::Foreign`] otherwise, counted);
    /// disable and e-stop engage are obeyed from anyone, as a stop button is.
    pub fn operator_request(&mut self, req: &OperatorRequest) -> Result<(), OperatorRequestError> {
        let stops = matches!(
            OperatorCommand::from_u32(req.command),
            Some(OperatorCommand::Disable | OperatorCommand::EStopEngage)
        );
        if !stops && self.gate.key().is_some_and(|k| !k.verify_operator(req)) {
            self.counters.foreign_requests += 1;
            return Err(OperatorRequestError::Foreign);
        }
        self.operator(req.command)
    }

    /// Handles an operator request (`OperatorRequest::command`).
    pub fn operator(&mut self, command: u32) -> Result<(), OperatorRequestError> {
        let cmd =
            OperatorCommand::from_u32(command).ok_or(OperatorRequestError::Unknown(command))?;
        let r = match cmd {
            OperatorCommand::Enable => self.enable(),
            OperatorCommand::Disable => {
                self.begin_stop(false);
                Ok(())
            }
            OperatorCommand::Reset => self.reset(),
            OperatorCommand::EStopEngage => {
                self.estop = true;
                self.latch(FaultCode::EStop, None);
                Ok(())
            }
            OperatorCommand::EStopRelease => {
                self.estop = false;
                Ok(())
            }
        };
        self.publish_status();
        r
    }

    pub(super) fn enable(&mut self) -> Result<(), OperatorRequestError> {
        if self.stop_requested {
            return Err(OperatorRequestError::Stopping);
        }
        if self.estop {
            return Err(OperatorRequestError::EStopEngaged);
        }
        if let Some(l) = self.latched {
            return Err(OperatorRequestError::FaultLatched(l.code));
        }
        if self.phase != Phase::Disabled {
            return Err(OperatorRequestError::NotDisabled(self.phase.name()));
        }
        self.applied = [0.0; MAX_JOINTS];
        self.missed = 0;
        self.stage = WatchdogStage::Fresh;
        self.phase = Phase::Enabling;
        self.ever_enabled = true;
        Ok(())
    }

    pub(super) fn reset(&mut self) -> Result<(), OperatorRequestError> {
        if self.estop {
            return Err(OperatorRequestError::EStopEngaged);
        }
        if self.phase != Phase::Disabled {
            return Err(OperatorRequestError::StillStopping);
        }
        let recent = self.last_accept_cycle.is_some_and(|c| self.cycle - c <= 2);
        if recent && !self.target_zero {
            return Err(OperatorRequestError::TorqueCommanded);
        }
        self.latched = None;
        self.info = FaultCode::NotEnabled;
        self.fault_reset = true;
        Ok(())
    }

    /// Asks for the stop sequence (SIGINT/SIGTERM): quick stop, then power off.
    pub fn request_stop(&mut self) {
        if !self.stop_requested {
            self.stop_requested = true;
            self.begin_stop(true);
            self.publish_status();
        }
    }

    /// Latches `PeerLost`: the lockstep controller stayed silent in wall-clock time.
    pub fn peer_lost(&mut self) {
        self.latch(FaultCode::PeerLost, None);
        self.publish_status();
    }

    pub(super) fn begin_stop(&mut self, quick: bool) {
        // A torque accepted before the stop never reaches the joints after a re-enable: only
        // commands accepted from now on can.
        self.target = [0.0; MAX_JOINTS];
        self.target_zero = true;
        self.have_target = false;
        match self.phase {
            Phase::Enabling | Phase::Running => self.phase = Phase::Stopping { quick },
            Phase::Stopping { quick: q } => self.phase = Phase::Stopping { quick: q || quick },
            Phase::Disabled => {
                if self.fb.power != Power::Disabled {
                    self.phase = Phase::Stopping { quick };
                }
            }
        }
    }

    pub(super) fn latch(&mut self, code: FaultCode, joint: Option<usize>) {
        if self.latched.is_none() {
            self.latched = Some(Latch { code, joint });
            self.counters.faults += 1;
        }
        self.begin_stop(true);
    }
}
