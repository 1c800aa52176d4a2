//! The bridge's CiA 402 [`DriveModel`] behind an emulated EtherCAT SubDevice: an
//! [`arm_ecat_emu::Application`] per drive, all sharing one arm ([`Mechanics`]).
//!
//! - Object dictionary: the PDO mapping/assignment objects (0x1600–0x1603, 0x1A00–0x1A03,
//!   0x1C12, 0x1C13, through [`PdoMap`]), 0x1000 (device type 0x00020192: CiA 402 servo drive),
//!   0x1008, 0x1018, 0x1C32/0x1C33 sub 1–2 (sync type, cycle time), and every object the drive
//!   model has (0x6040 … 0x605E).
//! - Cycle: like an SM2-synchronous drive, the drives and the mechanics advance one bus cycle
//!   each time the last drive of the line has received its outputs (so a test runs as fast as
//!   frames flow); once outputs have been missing for the drives' watchdog time they advance in
//!   real time, one cycle per cycle time, so the drives' own connection-loss reaction (0x6007)
//!   runs when frames stop.
//! - Inputs: sampled from the drive model, one cycle old when read (as on a real line).

use crate::drive::{DriveModel, ObjectValue};
use crate::emulated::Mechanics;
use crate::transport::*;
use arm_ecat_emu::pdo::{MappableObject, PdoDirection, PdoMap};
use arm_ecat_emu::{AbortCode, AlState, Application};
use arm_model::JointVector;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

/// Drives and mechanics of the emulated cabinet, shared by its SubDevices.
pub struct EmulatedArm {
    drives: Vec<DriveModel>,
    mech: Box<dyn Mechanics>,
    cycle_s: f64,
    /// Time since the last outputs, s.
    idle_s: f64,
    /// Cycles run on the drives' own clock since the last outputs.
    idle_steps: u64,
    cycles: u64,
    /// `cycles`, readable without the lock (the bridge's cycle thread stamps states with it).
    steps: Arc<AtomicU64>,
}

impl EmulatedArm {
    /// Drives in front of `mech` (one per joint), advancing `cycle_s` per bus cycle.
    pub fn new(drives: Vec<DriveModel>, mech: Box<dyn Mechanics>, cycle_s: f64) -> Self {
        assert_eq!(drives.len(), mech.n(), "one drive per joint");
        let mut arm = EmulatedArm {
            drives,
            mech,
            cycle_s,
            idle_s: 0.0,
            idle_steps: 0,
            cycles: 0,
            steps: Arc::new(AtomicU64::new(0)),
        };
        arm.sense();
        arm
    }

    fn sense(&mut self) {
        let q = self.mech.q();
        let qd = self.mech.qd();
        for (j, d) in self.drives.iter_mut().enumerate() {
            d.sense(q[j], qd[j]);
        }
    }

    fn step(&mut self) {
        let dt = self.cycle_s;
        let q = self.mech.q();
        let qd = self.mech.qd();
        let inertia = self.mech.inertia_diag();
        let mut tau = JointVector::zeros();
        let mut all_braked = true;
        for (j, d) in self.drives.iter_mut().enumerate() {
            tau[j] = d.tick(dt, q[j], qd[j], inertia[j]);
            all_braked &= !d.brake_open() && !d.state().is_powered();
        }
        self.mech.set_all_braked(all_braked);
        self.mech.step(&tau, dt);
        self.sense();
        self.cycles += 1;
        self.steps.store(self.cycles, Ordering::Release);
    }

    /// Drive `k`.
    pub fn drive(&self, k: usize) -> &DriveModel {
        &self.drives[k]
    }

    /// Drive `k`, mutably (fault injection).
    pub fn drive_mut(&mut self, k: usize) -> &mut DriveModel {
        &mut self.drives[k]
    }

    /// The mechanics.
    pub fn mechanics(&self) -> &dyn Mechanics {
        self.mech.as_ref()
    }

    /// Bus cycles the drives have run.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// The same count, shared and read without this arm's lock.
    pub fn step_counter(&self) -> Arc<AtomicU64> {
        Arc::clone(&self.steps)
    }
}

/// The shared arm handle.
pub type SharedArm = Arc<Mutex<EmulatedArm>>;

fn lock(arm: &SharedArm) -> MutexGuard<'_, EmulatedArm> {
    arm.lock().unwrap_or_else(|p| p.into_inner())
}

/// One emulated CiA 402 SubDevice: drive `k` of the shared arm with its object dictionary.
pub struct EmulatedDrive {
    k: usize,
    n: usize,
    serial: u32,
    arm: SharedArm,
    pdo: PdoMap,
    sync_type: [u16; 2],
    cycle_time_ns: [u32; 2],
}

/// The drive's mappable objects.
fn catalogue() -> Vec<MappableObject> {
    let o = |index, bits, direction| MappableObject {
        index,
        sub: 0,
        bits,
        direction,
    };
    vec![
        o(OBJ_CONTROLWORD, 16, PdoDirection::Rx),
        o(OBJ_MODE_OF_OPERATION, 8, PdoDirection::Rx),
        o(OBJ_TARGET_TORQUE, 16, PdoDirection::Rx),
        o(OBJ_STATUSWORD, 16, PdoDirection::Tx),
        o(OBJ_MODE_DISPLAY, 8, PdoDirection::Tx),
        o(OBJ_POSITION_ACTUAL, 32, PdoDirection::Tx),
        o(OBJ_VELOCITY_ACTUAL, 32, PdoDirection::Tx),
        o(OBJ_TORQUE_ACTUAL, 16, PdoDirection::Tx),
        o(OBJ_ERROR_CODE, 16, PdoDirection::Tx),
    ]
}

impl EmulatedDrive {
    /// Drive `k` of `n` in `arm`, with a vendor default mapping (controlword and target torque
    /// only; position and statusword only) that the MainDevice must replace in PRE-OP.
    pub fn new(k: usize, n: usize, arm: SharedArm) -> Self {
        EmulatedDrive {
            k,
            n,
            serial: 1000 + k as u32,
            arm,
            pdo: PdoMap::new(
                catalogue(),
                &[(OBJ_CONTROLWORD, 0), (OBJ_TARGET_TORQUE, 0)],
                &[(OBJ_STATUSWORD, 0), (OBJ_POSITION_ACTUAL, 0)],
            ),
            sync_type: [0; 2],
            cycle_time_ns: [0; 2],
        }
    }
}

fn abort(e: crate::drive::SdoAbortCode) -> AbortCode {
    AbortCode(e.0)
}

impl Application for EmulatedDrive {
    fn sdo_read(&mut self, index: u16, sub: u8) -> Result<Vec<u8>, AbortCode> {
        if PdoMap::handles(index) {
            return self.pdo.sdo_read(index, sub);
        }
        match (index, sub) {
            (0x1000, 0) => return Ok(0x0002_0192u32.to_le_bytes().to_vec()),
            (0x1008, 0) => return Ok(b"ARM-CIA402".to_vec()),
            (0x1018, 0) => return Ok(vec![4]),
            (0x1018, 1) => return Ok(0x0000_0e5au32.to_le_bytes().to_vec()),
            (0x1018, 2) => return Ok(0x0000_0402u32.to_le_bytes().to_vec()),
            (0x1018, 3) => return Ok(1u32.to_le_bytes().to_vec()),
            (0x1018, 4) => return Ok(self.serial.to_le_bytes().to_vec()),
            (0x1c32 | 0x1c33, 0) => return Ok(vec![2]),
            (0x1c32 | 0x1c33, 1) => {
                return Ok(self.sync_type[usize::from(index - 0x1c32)]
                    .to_le_bytes()
                    .to_vec())
            }
            (0x1c32 | 0x1c33, 2) => {
                return Ok(self.cycle_time_ns[usize::from(index - 0x1c32)]
                    .to_le_bytes()
                    .to_vec())
            }
            (0x1000 | 0x1008 | 0x1018 | 0x1c32 | 0x1c33, _) => {
                return Err(AbortCode::SUB_INDEX_DOES_NOT_EXIST)
            }
            _ => {}
        }
        let v = lock(&self.arm).drives[self.k]
            .read_object(index, sub)
            .map_err(abort)?;
        Ok(v.to_le_bytes()[..v.size()].to_vec())
    }

    fn sdo_write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), AbortCode> {
        if PdoMap::handles(index) {
            return self.pdo.sdo_write(index, sub, data);
        }
        match (index, sub) {
            (0x1c32 | 0x1c33, 1) => {
                let b = <[u8; 2]>::try_from(data).map_err(|_| AbortCode::LENGTH_MISMATCH)?;
                let v = u16::from_le_bytes(b);
                // 0 free run, 1 SM-synchronous, 2 DC SYNC0.
                if v > 2 {
                    return Err(AbortCode::VALUE_RANGE);
                }
                self.sync_type[usize::from(index - 0x1c32)] = v;
                return Ok(());
            }
            (0x1c32 | 0x1c33, 2) => {
                let b = <[u8; 4]>::try_from(data).map_err(|_| AbortCode::LENGTH_MISMATCH)?;
                self.cycle_time_ns[usize::from(index - 0x1c32)] = u32::from_le_bytes(b);
                return Ok(());
            }
            (0x1000 | 0x1008 | 0x1018, _) => return Err(AbortCode::READ_ONLY),
            _ => {}
        }
        let mut arm = lock(&self.arm);
        let d = &mut arm.drives[self.k];
        let like = d.read_object(index, sub).map_err(abort)?;
        let v = ObjectValue::from_le_bytes(like, data).map_err(abort)?;
        d.write_object(index, sub, v).map_err(abort)
    }

    fn process_outputs(&mut self, rx: &[u8]) {
        let mut out = AxisOutputs::default();
        self.pdo.unpack_outputs(rx, |index, _sub, b| match index {
            OBJ_CONTROLWORD => out.controlword = u16::from_le_bytes([b[0], b[1]]),
            OBJ_MODE_OF_OPERATION => out.mode_of_operation = b[0] as i8,
            OBJ_TARGET_TORQUE => out.target_torque = i16::from_le_bytes([b[0], b[1]]),
            _ => {}
        });
        let mut arm = lock(&self.arm);
        arm.drives[self.k].on_outputs(&out);
        if self.k + 1 == self.n {
            arm.idle_s = 0.0;
            arm.idle_steps = 0;
            arm.step();
        }
    }

    fn process_inputs(&mut self, tx: &mut [u8]) {
        let mut arm = lock(&self.arm);
        let i = arm.drives[self.k].inputs();
        self.pdo.pack_inputs(tx, |index, _sub, b| match index {
            OBJ_STATUSWORD => b.copy_from_slice(&i.statusword.to_le_bytes()),
            OBJ_MODE_DISPLAY => b[0] = i.mode_display as u8,
            OBJ_POSITION_ACTUAL => b.copy_from_slice(&i.position_actual.to_le_bytes()),
            OBJ_VELOCITY_ACTUAL => b.copy_from_slice(&i.velocity_actual.to_le_bytes()),
            OBJ_TORQUE_ACTUAL => b.copy_from_slice(&i.torque_actual.to_le_bytes()),
            OBJ_ERROR_CODE => b.copy_from_slice(&i.error_code.to_le_bytes()),
            _ => {}
        });
        arm.drives[self.k].clear_glitch();
    }

    fn tick(&mut self, dt: Duration) {
        if self.k != 0 {
            return;
        }
        let mut arm = lock(&self.arm);
        arm.idle_s += dt.as_secs_f64();
        // Outputs missing for the drives' watchdog time: from then on the drives run on their
        // own clock, catching up with real time (host jitter shorter than that adds no cycle).
        let watchdog = arm
            .drives
            .first()
            .map_or(4, |d| d.params().watchdog_cycles.max(2));
        if arm.idle_s >= f64::from(watchdog) * arm.cycle_s {
            let due = (arm.idle_s / arm.cycle_s).floor() as u64;
            while arm.idle_steps < due {
                arm.step();
                arm.idle_steps += 1;
            }
        }
    }

    fn process_data_sizes(&self) -> Option<(usize, usize)> {
        Some(self.pdo.sizes())
    }

    fn al_state_changed(&mut self, state: AlState, _error: bool) {
        self.pdo.set_editable(state == AlState::PreOp);
    }
}
