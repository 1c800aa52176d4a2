//! Only the launch's controller and supervisor move the arm: with a launch key the core
//! refuses unsigned or wrongly signed commands (a stream of them latches a fault) and
//! enable/reset/release requests, while anyone may still stop it.

use arm_interfaces::{
    ControlLaw, FaultCode, JointCommand, LaunchKey, OperatorCommand, OperatorRequest,
};
use arm_loop::gate::CommandRejectError;
use arm_loop::{
    Actuation, Feedback, Hardware, LoopCore, LoopSettings, OperatorRequestError, Phase, Power,
    PowerRequest, FOREIGN_COMMANDS_LATCH,
};

/// One joint that applies what it is given and reports it as its measured torque.
#[derive(Default)]
struct Joint {
    on: bool,
    tau: f64,
}

impl Hardware for Joint {
    fn n(&self) -> usize {
        1
    }
    fn simulated(&self) -> bool {
        true
    }
    fn write(&mut self, act: &Actuation) {
        self.on = act.request == PowerRequest::Enable;
        self.tau = if self.on { act.tau[0] } else { 0.0 };
    }
    fn read(&mut self, fb: &mut Feedback) {
        fb.fresh = true;
        fb.tau_measured[0] = self.tau;
        fb.power = if self.on {
            Power::Enabled
        } else {
            Power::Disabled
        };
    }
}

const KEY: LaunchKey = LaunchKey::from_bytes([0x5a; 16]);

fn core() -> LoopCore<Joint> {
    let mut s = LoopSettings::simple(1_000_000, &[50.0], 100);
    s.limits.slew_nm_per_cycle[0] = 1e3;
    LoopCore::new(Joint::default(), s).with_key(Some(KEY))
}

fn request(seq: u64, c: OperatorCommand, key: Option<&LaunchKey>) -> OperatorRequest {
    let mut r = OperatorRequest::new(seq, c);
    if let Some(k) = key {
        k.sign_operator(&mut r);
    }
    r
}

/// A command answering the current state, as a controller builds it; signed with `key`.
fn command(core: &LoopCore<Joint>, seq: u64, tau: f64, key: Option<&LaunchKey>) -> JointCommand {
    let s = core.state();
    let mut c = JointCommand::zeroed(1, ControlLaw::Rbf);
    c.seq = seq;
    c.state_seq = s.seq;
    c.state_stamp_ns = s.stamp_ns;
    c.state_publish_mono_ns = s.publish_mono_ns;
    c.tau[0] = tau;
    if let Some(k) = key {
        k.sign_command(&mut c);
    }
    c
}

/// Enabled by a signed request and running on signed commands of `tau`.
fn running() -> (LoopCore<Joint>, u64) {
    let mut core = core();
    core.operator_request(&request(1, OperatorCommand::Enable, Some(&KEY)))
        .unwrap();
    let mut seq = 0;
    for _ in 0..4 {
        seq += 1;
        core.offer(&command(&core, seq, 1.0, Some(&KEY))).unwrap();
        core.tick();
    }
    assert_eq!(core.phase(), Phase::Running);
    assert_eq!(core.applied_torque()[0], 1.0);
    (core, seq)
}

#[test]
fn forged_enable_reset_and_release_are_refused_and_counted() {
    let mut core = core();
    let other = LaunchKey::from_bytes([1; 16]);
    for (i, c) in [
        OperatorCommand::Enable,
        OperatorCommand::Reset,
        OperatorCommand::EStopRelease,
    ]
    .into_iter()
    .enumerate()
    {
        let key = if i == 1 { Some(&other) } else { None };
        assert_eq!(
            core.operator_request(&request(i as u64, c, key)),
            Err(OperatorRequestError::Foreign),
            "{c:?}"
        );
    }
    core.tick();
    core.tick();
    assert_eq!(
        core.phase(),
        Phase::Disabled,
        "a forged enable powered the arm"
    );
    assert_eq!(core.counters().foreign_requests, 3);
    // The supervisor's own enable works.
    core.operator_request(&request(9, OperatorCommand::Enable, Some(&KEY)))
        .unwrap();
    core.tick();
    assert_ne!(core.phase(), Phase::Disabled);
}

#[test]
fn anyone_may_stop_the_arm() {
    let (mut core, _) = running();
    core.operator_request(&request(5, OperatorCommand::EStopEngage, None))
        .unwrap();
    assert!(core.estop());
    assert_eq!(core.latched().map(|l| l.code), Some(FaultCode::EStop));
    // ... but not release it.
    assert_eq!(
        core.operator_request(&request(6, OperatorCommand::EStopRelease, None)),
        Err(OperatorRequestError::Foreign)
    );
    assert!(core.estop());
}

#[test]
fn a_valid_looking_foreign_stream_is_never_applied_and_latches_a_fault() {
    let (mut core, seq) = running();
    // Right seq (ahead of the controller's), right stamps, finite torque: unsigned.
    for i in 1..FOREIGN_COMMANDS_LATCH {
        let forged = command(&core, seq + 100 + i, 40.0, None);
        assert_eq!(
            core.offer(&forged),
            Err(CommandRejectError::Foreign { seq: forged.seq })
        );
        core.tick();
        assert_eq!(
            core.applied_torque()[0],
            1.0,
            "a foreign torque was applied"
        );
        assert!(core.latched().is_none(), "latched before a stream");
        // The controller's own commands still pass: the forged seq did not make them old.
        core.offer(&command(&core, seq + i, 1.0, Some(&KEY)))
            .unwrap();
    }
    let forged = command(&core, seq + 500, 40.0, None);
    assert!(core.offer(&forged).is_err());
    assert_eq!(
        core.latched().map(|l| l.code),
        Some(FaultCode::ForeignCommands)
    );
    assert_eq!(core.gate_counters().foreign, FOREIGN_COMMANDS_LATCH);
    core.tick();
    assert!(core.applied_torque()[0].abs() < 1.0 + 1e-12);
    assert!(
        matches!(core.phase(), Phase::Stopping { .. } | Phase::Disabled),
        "the latch stops the arm"
    );
}

#[test]
fn without_a_key_nothing_is_checked() {
    let mut core = LoopCore::new(
        Joint::default(),
        LoopSettings::simple(1_000_000, &[50.0], 100),
    );
    core.operator_request(&request(1, OperatorCommand::Enable, None))
        .unwrap();
    let c = command(&core, 1, 1.0, None);
    assert_eq!(core.offer(&c), Ok(()));
}
