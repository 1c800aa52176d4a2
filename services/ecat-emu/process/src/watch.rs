//! The emulated drives, watched: [`Watched`] puts the bridge's own emulated CiA 402 SubDevice
//! ([`EmulatedDrive`], unchanged) behind each ESC and reports what the drive side sees — AL state
//! changes, CiA 402 state changes, and the moment a drive that could apply torque has its torque
//! at zero and its brake engaged — to an [`Observer`] shared by the line, on the emulator's own
//! thread, as it happens (so each event's time stamp is the moment of the change, within the
//! emulator's poll interval).

use crate::events::Event;
use arm_bridge::cia402::State;
use arm_bridge::transport::ethercat::{EmulatedDrive, SharedArm};
use arm_ecat_emu::{AbortCode, AlState, Application};
use arm_interfaces::clock::monotonic_ns;
use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

/// What the observer last saw of one drive.
#[derive(Debug, Clone, Copy)]
struct Seen {
    state: State,
    /// Powered or with the brake open: the drive can apply torque.
    torque_possible: bool,
    last_outputs_ns: u64,
}

/// Watches every drive of the emulated arm and sends [`Event`]s.
pub struct Observer {
    arm: SharedArm,
    cycle_s: f64,
    seen: Mutex<Vec<Seen>>,
    events: Mutex<Sender<Event>>,
}

fn name(s: AlState) -> &'static str {
    match s {
        AlState::Init => "INIT",
        AlState::PreOp => "PRE-OP",
        AlState::Bootstrap => "BOOT",
        AlState::SafeOp => "SAFE-OP",
        AlState::Op => "OP",
    }
}

impl Observer {
    /// An observer of `n` drives of `arm`, the bus cycle `cycle_s` s; events go to `events`.
    pub fn new(arm: SharedArm, n: usize, cycle_s: f64, events: Sender<Event>) -> Self {
        let now = monotonic_ns();
        let seen = {
            let a = arm.lock().unwrap_or_else(|p| p.into_inner());
            (0..n)
                .map(|k| Seen {
                    state: a.drive(k).state(),
                    torque_possible: false,
                    last_outputs_ns: now,
                })
                .collect()
        };
        Observer {
            arm,
            cycle_s,
            seen: Mutex::new(seen),
            events: Mutex::new(events),
        }
    }

    fn seen(&self) -> MutexGuard<'_, Vec<Seen>> {
        self.seen.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn send(&self, e: Event) {
        // A closed receiver means the process is stopping: nothing left to tell.
        let _ = self
            .events
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .send(e);
    }

    /// Drive `k` received outputs now.
    fn outputs(&self, k: usize) {
        if let Some(s) = self.seen().get_mut(k) {
            s.last_outputs_ns = monotonic_ns();
        }
    }

    /// Drive `k`'s ESC went from `from` to `to`.
    fn al_state(&self, k: usize, from: AlState, to: AlState, error: bool) {
        self.send(Event::AlState {
            drive: k,
            from: name(from).into(),
            to: name(to).into(),
            error,
            mono_ns: monotonic_ns(),
        });
    }

    /// Compares every drive with what was seen last and reports the changes.
    fn check(&self) {
        let now = monotonic_ns();
        let mut out = Vec::new();
        {
            let arm = self.arm.lock().unwrap_or_else(|p| p.into_inner());
            let mut seen = self.seen();
            for (k, s) in seen.iter_mut().enumerate() {
                let d = arm.drive(k);
                let state = d.state();
                if state != s.state {
                    out.push(Event::Cia402 {
                        drive: k,
                        state: format!("{state:?}"),
                        mono_ns: now,
                    });
                    s.state = state;
                }
                let inputs = d.inputs();
                let possible = state.is_powered() || d.brake_open();
                if possible {
                    s.torque_possible = true;
                } else if s.torque_possible && inputs.torque_actual == 0 {
                    s.torque_possible = false;
                    let since_s = now.saturating_sub(s.last_outputs_ns) as f64 * 1e-9;
                    out.push(Event::TorqueOff {
                        drive: k,
                        mono_ns: now,
                        last_outputs_mono_ns: s.last_outputs_ns,
                        since_outputs_s: since_s,
                        since_outputs_cycles: since_s / self.cycle_s,
                        state: format!("{state:?}"),
                        torque_actual_permille: inputs.torque_actual,
                        brake_engaged: !d.brake_open(),
                        error_code: inputs.error_code,
                    });
                }
            }
        }
        for e in out {
            self.send(e);
        }
    }
}

/// Drive `k` of the line: the bridge's [`EmulatedDrive`], reporting to the [`Observer`].
pub struct Watched {
    k: usize,
    inner: EmulatedDrive,
    al: AlState,
    observer: Arc<Observer>,
}

impl Watched {
    /// Drive `k` (line order), `inner`, reporting to `observer`.
    pub fn new(k: usize, inner: EmulatedDrive, observer: Arc<Observer>) -> Self {
        Watched {
            k,
            inner,
            al: AlState::Init,
            observer,
        }
    }
}

impl Application for Watched {
    fn sdo_read(&mut self, index: u16, sub: u8) -> Result<Vec<u8>, AbortCode> {
        self.inner.sdo_read(index, sub)
    }

    fn sdo_write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), AbortCode> {
        self.inner.sdo_write(index, sub, data)
    }

    fn process_outputs(&mut self, rx: &[u8]) {
        self.observer.outputs(self.k);
        self.inner.process_outputs(rx);
        self.observer.check();
    }

    fn process_inputs(&mut self, tx: &mut [u8]) {
        self.inner.process_inputs(tx);
    }

    fn tick(&mut self, dt: Duration) {
        self.inner.tick(dt);
        if self.k == 0 {
            // Drive 0 runs the line's own clock when outputs are missing (EmulatedDrive::tick).
            self.observer.check();
        }
    }

    fn process_data_sizes(&self) -> Option<(usize, usize)> {
        self.inner.process_data_sizes()
    }

    fn al_state_changed(&mut self, state: AlState, error: bool) {
        self.inner.al_state_changed(state, error);
        if state != self.al {
            self.observer.al_state(self.k, self.al, state, error);
            self.al = state;
        }
    }
}
