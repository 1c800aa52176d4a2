//! [`EmulatedBus`]: a line of emulated CiA 402 drives behind the [`Transport`] trait, with the
//! arm's rigid-body dynamics behind the drives, and fault injection.
//!
//! Each cycle, as on a real EtherCAT line where one frame both reads and writes:
//! 1. the inputs are sampled (encoders at the current joint state, statuswords of the drives'
//!    current states) — unless the frame is lost or late;
//! 2. the outputs are latched into every [`DriveModel`] ([`DriveModel::on_outputs`]);
//! 3. each drive advances one cycle ([`DriveModel::tick`]: state machine, brake, quick stop,
//!    torque clamp) and returns its joint torque;
//! 4. the [`Mechanics`] integrate one cycle with those torques (all brakes closed = joints
//!    locked).
//!
//! The mechanics are [`PlantMechanics`] (the plant library's [`arm_plant::Plant`]: the true
//! robot's full rigid-body dynamics, payload, disturbances, environment and sensors, from the
//! scenario's `[plant]` table as the plant process builds it) in the process, or
//! [`RigidRotors`] (independent rotors) for focused tests.
//!
//! What of a cabinet's path the emulation models, item by item (the simulator of a cabinet,
//! `arm launch sim --cabinet`, is this bus behind the bridge's drive line):
//! - **command delay**: one cycle — a frame samples the inputs before it latches the outputs,
//!   so the command answering the state of exchange k acts from exchange k + 1. The cabinet's
//!   `transport.command_delay_cycles` makes it 0 (the outputs act before the inputs are
//!   sampled: the best an in-cycle exchange could do) or d ≥ 2 (the outputs wait d − 1 more
//!   frames, as behind a drive's command filter);
//! - **torque resolution**: target torque 0x6071 is an integer ‰ of the rated torque (the
//!   bridge rounds, the drive applies the integer);
//! - **torque limits**: the drive clamps at its max torque 0x6072 (the cabinet's limit, set by
//!   SDO at start-up); the slew and torque limits of the safety net are the bridge's loop core;
//! - **encoder resolution**: position actual 0x6064 in counts of the motor encoder through the
//!   gear (`encoder_counts_per_rev`);
//! - **velocity**: velocity actual 0x606C in counts/s: the sensed joint velocity (an ideal
//!   estimate, rounded to 1 count/s), or with `velocity_window_cycles = N` the encoder
//!   differentiated over N cycles, as a drive computes it ([`crate::velocity`]);
//! - **the drive's watchdog**: connection-loss reaction 0x6007 after `drive_watchdog_cycles`
//!   without outputs, and the SyncManager watchdog (SubDevices leave OP);
//! - **the enabling**: the CiA 402 state machine, the holding brake's release time, the
//!   quick stop and the fault reaction.
//!
//! Faults ([`InjectedFault`]) are injected at once ([`EmulatedBus::inject`]) or at a bus time
//! ([`EmulatedBus::schedule`], or `[[transport.fault]]` in the cabinet file): dropped cycles
//! (no frame: outputs not delivered, inputs not updated), late cycles (inputs one period old),
//! a drive fault on axis k, an encoder glitch on axis k, and a bus loss (frames stop for good:
//! the drives' watchdogs trip and their SubDevices leave OP).
//!
//! # Examples
//!
//! ```
//! use arm_bridge::emulated::{EmulatedBus, RigidRotors};
//! use arm_bridge::cabinet::Cabinet;
//! use arm_bridge::transport::{AxisInputs, AxisOutputs, Transport};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../launch/cabinets/emulated.toml"))?;
//! let cabinet = Cabinet::from_toml(&text, "emulated.toml")?;
//! let rotors = RigidRotors::new(&[1.0; 6], &[0.5; 6], &[0.0; 6]);
//! let mut bus = EmulatedBus::from_cabinet(&cabinet, Box::new(rotors));
//! bus.open(&arm_bridge::drives::bus_setup(&cabinet))?;
//! let out = [AxisOutputs::default(); 6];
//! let mut inp = [AxisInputs::default(); 6];
//! assert!(bus.exchange(&out, &mut inp).working_counter_ok);
//! # Ok(()) }
//! ```

use crate::cabinet::{AxisConfig, Cabinet, FaultInjection, MAX_EMULATED_DELAY_CYCLES};
use crate::drive::{DriveModel, DriveParams, ObjectValue, SdoAbortCode, ERROR_POWER_SECTION};
use crate::transport::*;
use arm_model::{JointVector, Robot};

/// The joint-side mechanics behind the emulated drives.
pub trait Mechanics: Send {
    /// Number of joints.
    fn n(&self) -> usize;
    /// Joint positions, rad.
    fn q(&self) -> JointVector;
    /// Joint velocities, rad/s.
    fn qd(&self) -> JointVector;
    /// What the joints' sensors give the drives' encoders: position (rad) and velocity (rad/s).
    /// The true state unless the mechanics model their sensors.
    fn sensed(&self) -> (JointVector, JointVector) {
        (self.q(), self.qd())
    }
    /// Diagonal of the joint-space inertia at the current position, kg·m² (the load each drive
    /// has tuned its loops for).
    fn inertia_diag(&self) -> JointVector;
    /// Locks (`true`) or frees every joint (all holding brakes closed).
    fn set_all_braked(&mut self, braked: bool);
    /// Integrates one cycle of `dt` s with joint torques `tau`, N·m.
    fn step(&mut self, tau: &JointVector, dt: f64);
}

/// The plant library's rigid-body simulator as the emulated arm.
pub struct PlantMechanics {
    plant: arm_plant::Plant,
}

impl PlantMechanics {
    /// Builds the true robot from `robot` and the scenario's `[plant]` table, at rest at `q0`.
    pub fn new(
        robot: &Robot,
        cfg: &arm_plant::PlantConfig,
        q0: JointVector,
    ) -> Result<Self, arm_plant::PlantConfigError> {
        Ok(PlantMechanics {
            plant: arm_plant::Plant::new(robot, cfg, q0)?,
        })
    }

    /// The simulator.
    pub fn plant(&self) -> &arm_plant::Plant {
        &self.plant
    }
}

impl Mechanics for PlantMechanics {
    fn n(&self) -> usize {
        self.plant.n()
    }
    fn q(&self) -> JointVector {
        *self.plant.q()
    }
    fn qd(&self) -> JointVector {
        *self.plant.qd()
    }
    /// The plant's sensor model (`[plant.sensors]`: quantisation, noise, delay), as the plant
    /// process publishes it; the drives then encode it in counts.
    fn sensed(&self) -> (JointVector, JointVector) {
        let m = self.plant.measure();
        (m.q, m.qd)
    }
    fn inertia_diag(&self) -> JointVector {
        let m = arm_model::crba::mass_matrix(self.plant.true_robot(), self.plant.q());
        let mut d = JointVector::zeros();
        for j in 0..self.plant.n() {
            d[j] = m[(j, j)];
        }
        d
    }
    fn set_all_braked(&mut self, braked: bool) {
        if braked != self.plant.is_held() {
            self.plant.set_held(braked);
        }
    }
    fn step(&mut self, tau: &JointVector, dt: f64) {
        self.plant.step(tau, dt);
    }
}

/// Independent rigid rotors: `J q̈ = τ − b q̇ − τ_load` per joint (a real, if decoupled, rigid
/// body per joint), integrated with 4 semi-implicit Euler substeps per cycle.
#[derive(Debug, Clone)]
pub struct RigidRotors {
    n: usize,
    inertia: JointVector,
    viscous: JointVector,
    load: JointVector,
    q: JointVector,
    qd: JointVector,
    braked: bool,
}

impl RigidRotors {
    /// Rotors of inertia `inertia` (kg·m²), viscous friction `viscous` (N·m·s/rad) and a
    /// constant load torque `load` (N·m, e.g. gravity), at rest at 0.
    pub fn new(inertia: &[f64], viscous: &[f64], load: &[f64]) -> Self {
        let n = inertia.len();
        let v = |x: &[f64]| {
            let mut o = JointVector::zeros();
            o.as_mut_slice()[..n].copy_from_slice(&x[..n]);
            o
        };
        RigidRotors {
            n,
            inertia: v(inertia),
            viscous: v(viscous),
            load: v(load),
            q: JointVector::zeros(),
            qd: JointVector::zeros(),
            braked: false,
        }
    }

    /// Sets the state (rad, rad/s).
    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) {
        self.q.as_mut_slice()[..self.n].copy_from_slice(q);
        self.qd.as_mut_slice()[..self.n].copy_from_slice(qd);
    }
}

impl Mechanics for RigidRotors {
    fn n(&self) -> usize {
        self.n
    }
    fn q(&self) -> JointVector {
        self.q
    }
    fn qd(&self) -> JointVector {
        self.qd
    }
    fn inertia_diag(&self) -> JointVector {
        self.inertia
    }
    fn set_all_braked(&mut self, braked: bool) {
        self.braked = braked;
        if braked {
            self.qd = JointVector::zeros();
        }
    }
    fn step(&mut self, tau: &JointVector, dt: f64) {
        if self.braked {
            return;
        }
        let h = dt / 4.0;
        for _ in 0..4 {
            for j in 0..self.n {
                let a = (tau[j] - self.viscous[j] * self.qd[j] - self.load[j]) / self.inertia[j];
                self.qd[j] += a * h;
                self.q[j] += self.qd[j] * h;
            }
        }
    }
}

/// A fault the emulated bus can inject.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InjectedFault {
    /// The next `cycles` frames are lost (outputs not delivered, inputs not updated).
    Drop {
        /// Number of cycles.
        cycles: u32,
    },
    /// The next `cycles` frames come back late (inputs one period old).
    Late {
        /// Number of cycles.
        cycles: u32,
    },
    /// Drive `axis` faults with `error_code` (0x603F).
    DriveFault {
        /// 0-based axis.
        axis: usize,
        /// The error code.
        error_code: u16,
    },
    /// The next position sample of `axis` is off by `counts`.
    EncoderGlitch {
        /// 0-based axis.
        axis: usize,
        /// The jump, counts.
        counts: i32,
    },
    /// Frames stop for good (cable pulled): until [`EmulatedBus::restore_bus`].
    BusLoss,
}

impl InjectedFault {
    /// The fault a `[[transport.fault]]` entry describes (validated by the cabinet loader).
    pub fn from_config(f: &FaultInjection) -> Option<Self> {
        Some(match f.kind.as_str() {
            "drop" => InjectedFault::Drop { cycles: f.cycles },
            "late" => InjectedFault::Late { cycles: f.cycles },
            "drive-fault" => InjectedFault::DriveFault {
                axis: f.axis,
                error_code: ERROR_POWER_SECTION,
            },
            "encoder-glitch" => InjectedFault::EncoderGlitch {
                axis: f.axis,
                counts: f.counts,
            },
            "bus-loss" => InjectedFault::BusLoss,
            _ => return None,
        })
    }
}

/// The emulated drive behind `axis` of `cabinet`: the axis's units, torque limit and ceiling,
/// its velocity window and the cabinet's drive watchdog, with a brake that opens in
/// `brake_release_s` (s). One description for both emulated paths (the emulated bus and the
/// SubDevices of the EtherCAT emulator).
pub fn drive_params(cabinet: &Cabinet, axis: &AxisConfig, brake_release_s: f64) -> DriveParams {
    let mut p = DriveParams::new(axis.emulated_units(), axis.torque_limit_nm);
    if let Some(ceiling) = axis.emulated_max_torque_permille {
        p.max_torque_ceiling_permille = ceiling;
    }
    p.brake_release_s = brake_release_s;
    p.watchdog_cycles = cabinet.watchdog.drive_watchdog_cycles;
    p.velocity_window_cycles = axis.velocity_window_cycles;
    p
}

/// Emulated drives and mechanics behind the [`Transport`] trait; see the module doc.
pub struct EmulatedBus {
    drives: Vec<DriveModel>,
    mech: Box<dyn Mechanics>,
    cycle_ns: u64,
    cycle: u64,
    opened: bool,
    esc_op: bool,
    bus_lost: bool,
    drop_cycles: u32,
    late_cycles: u32,
    frames_missed: u32,
    watchdog_cycles: u32,
    schedule: Vec<(u64, InjectedFault)>,
    previous: [AxisInputs; MAX_AXES],
    delay_cycles: u32,
    // `CLOCK_MONOTONIC` at open, ns, and the arm's steps when the last inputs were sampled.
    opened_mono_ns: u64,
    sampled_steps: u64,
    // Outputs waiting `delay_cycles - 1` more frames (oldest at `pipeline_next`).
    pipeline: [[AxisOutputs; MAX_AXES]; MAX_EMULATED_DELAY_CYCLES as usize],
    pipeline_next: usize,
}

impl EmulatedBus {
    /// A bus of `drives` in front of `mech` (same joint count), cycling every `cycle_ns`.
    pub fn new(drives: Vec<DriveModel>, mech: Box<dyn Mechanics>, cycle_ns: u64) -> Self {
        assert_eq!(drives.len(), mech.n(), "one drive per joint");
        let mut bus = EmulatedBus {
            drives,
            mech,
            cycle_ns,
            cycle: 0,
            opened: false,
            esc_op: false,
            bus_lost: false,
            drop_cycles: 0,
            late_cycles: 0,
            frames_missed: 0,
            watchdog_cycles: 4,
            schedule: Vec::new(),
            previous: [AxisInputs::default(); MAX_AXES],
            delay_cycles: 1,
            opened_mono_ns: 0,
            sampled_steps: 0,
            pipeline: [[AxisOutputs::default(); MAX_AXES]; MAX_EMULATED_DELAY_CYCLES as usize],
            pipeline_next: 0,
        };
        bus.sense();
        bus
    }

    /// The cabinet's drives (units from `[[axis]]`, brake holding the torque limit) in front
    /// of `mech`, with the cabinet's `[[transport.fault]]` entries scheduled.
    pub fn from_cabinet(cabinet: &Cabinet, mech: Box<dyn Mechanics>) -> Self {
        let drives = cabinet
            .axes
            .iter()
            // The cabinet's brake-release delay is the brakes' opening time: the drive's
            // brake opens as the bridge's wait ends (the drive counts from its own
            // "operation enabled", a cycle before the bridge sees it).
            .map(|a| DriveModel::new(drive_params(cabinet, a, cabinet.enable.brake_release_s)))
            .collect();
        let mut bus = EmulatedBus::new(drives, mech, cabinet.cycle_ns())
            .with_command_delay(cabinet.transport.command_delay_cycles);
        for f in &cabinet.transport.faults {
            if let Some(fault) = InjectedFault::from_config(f) {
                bus.schedule(f.at_s, fault);
            }
        }
        bus
    }

    /// The command delay, cycles (see the module doc; default 1).
    ///
    /// # Panics
    /// If `cycles` exceeds [`MAX_EMULATED_DELAY_CYCLES`] (the cabinet file is validated first).
    pub fn with_command_delay(mut self, cycles: u32) -> Self {
        assert!(
            cycles <= MAX_EMULATED_DELAY_CYCLES,
            "command delay {cycles}"
        );
        self.delay_cycles = cycles;
        self
    }

    /// Samples every drive's inputs into `inputs` (one period old if `late`); `steps`: the
    /// arm's integration steps so far.
    fn sample(&mut self, inputs: &mut [AxisInputs], late: bool, steps: u64) {
        self.sampled_steps = steps.saturating_sub(u64::from(late));
        for (j, d) in self.drives.iter_mut().enumerate() {
            let now = d.inputs();
            inputs[j] = if late { self.previous[j] } else { now };
            self.previous[j] = now;
            d.clear_glitch();
        }
    }

    /// Latches into the drives the outputs due this frame: `outputs` itself with a delay of 0
    /// or 1, else those of `delay_cycles - 1` frames ago.
    fn latch(&mut self, outputs: &[AxisOutputs]) {
        let n = self.drives.len();
        let extra = self.delay_cycles.saturating_sub(1) as usize;
        if extra == 0 {
            for (d, o) in self.drives.iter_mut().zip(outputs) {
                d.on_outputs(o);
            }
            return;
        }
        let slot = &mut self.pipeline[self.pipeline_next];
        for (j, d) in self.drives.iter_mut().enumerate() {
            d.on_outputs(&slot[j]);
        }
        slot[..n].copy_from_slice(&outputs[..n]);
        self.pipeline_next = (self.pipeline_next + 1) % extra;
    }

    /// Injects `fault` now (it acts in the next exchange).
    pub fn inject(&mut self, fault: InjectedFault) {
        match fault {
            InjectedFault::Drop { cycles } => self.drop_cycles += cycles,
            InjectedFault::Late { cycles } => self.late_cycles += cycles,
            InjectedFault::DriveFault { axis, error_code } => {
                if let Some(d) = self.drives.get_mut(axis) {
                    d.inject_fault(error_code)
                }
            }
            InjectedFault::EncoderGlitch { axis, counts } => {
                if let Some(d) = self.drives.get_mut(axis) {
                    d.inject_encoder_glitch(counts)
                }
            }
            InjectedFault::BusLoss => self.bus_lost = true,
        }
    }

    /// Injects `fault` when the bus time reaches `at_s` (s since open).
    pub fn schedule(&mut self, at_s: f64, fault: InjectedFault) {
        let cycle = (at_s * 1e9 / self.cycle_ns as f64).round() as u64;
        self.schedule.push((cycle, fault));
        self.schedule.sort_by_key(|(c, _)| std::cmp::Reverse(*c));
    }

    /// Frames flow again after a [`InjectedFault::BusLoss`] (the SubDevices stay out of OP
    /// until the bus is opened again).
    pub fn restore_bus(&mut self) {
        self.bus_lost = false;
    }

    /// Drive `k`.
    pub fn drive(&self, k: usize) -> &DriveModel {
        &self.drives[k]
    }

    /// The mechanics.
    pub fn mechanics(&self) -> &dyn Mechanics {
        self.mech.as_ref()
    }

    /// Bus time, s since open.
    pub fn time_s(&self) -> f64 {
        self.cycle as f64 * self.cycle_ns as f64 * 1e-9
    }

    fn sense(&mut self) {
        let (q, qd) = self.mech.sensed();
        for (j, d) in self.drives.iter_mut().enumerate() {
            d.sense(q[j], qd[j]);
        }
    }
}

impl Transport for EmulatedBus {
    fn open(&mut self, setup: &BusSetup) -> Result<BusInfo, TransportOpenError> {
        if setup.axes.len() != self.drives.len() {
            return Err(TransportOpenError::AxisCount {
                expected: setup.axes.len(),
                found: self.drives.len(),
            });
        }
        let sdo = |axis: usize, index: u16| {
            move |e: SdoAbortCode| TransportOpenError::Sdo {
                axis,
                index,
                sub: 0,
                reason: e.to_string(),
            }
        };
        let mut axes = Vec::with_capacity(self.drives.len());
        for (k, (d, s)) in self.drives.iter_mut().zip(&setup.axes).enumerate() {
            d.write_object(
                OBJ_MODE_OF_OPERATION,
                0,
                ObjectValue::I8(s.mode_of_operation),
            )
            .map_err(sdo(k, OBJ_MODE_OF_OPERATION))?;
            d.write_object(OBJ_MAX_TORQUE, 0, ObjectValue::U16(s.max_torque_permille))
                .map_err(sdo(k, OBJ_MAX_TORQUE))?;
            d.write_object(
                OBJ_ABORT_CONNECTION_OPTION,
                0,
                ObjectValue::I16(s.abort_connection_option),
            )
            .map_err(sdo(k, OBJ_ABORT_CONNECTION_OPTION))?;
            d.write_object(
                OBJ_QUICK_STOP_OPTION,
                0,
                ObjectValue::I16(s.quick_stop_option),
            )
            .map_err(sdo(k, OBJ_QUICK_STOP_OPTION))?;
            d.write_object(
                OBJ_FAULT_REACTION_OPTION,
                0,
                ObjectValue::I16(s.fault_reaction_option),
            )
            .map_err(sdo(k, OBJ_FAULT_REACTION_OPTION))?;
            let read = |index: u16| d.read_object(index, 0).map_err(sdo(k, index));
            let rated = read(OBJ_RATED_TORQUE)?.as_i64() as u32;
            let max = read(OBJ_MAX_TORQUE)?.as_i64() as u16;
            let mode = read(OBJ_MODE_OF_OPERATION)?.as_i64() as i8;
            axes.push(AxisReadback {
                rated_torque_mnm: rated,
                max_torque_permille: max,
                mode_of_operation: mode,
            });
        }
        self.watchdog_cycles = setup.drive_watchdog_cycles;
        self.opened = true;
        // The arm's clock from here: now, less the steps it has made (its time is its steps).
        self.opened_mono_ns =
            arm_interfaces::clock::monotonic_ns().saturating_sub(self.cycle * self.cycle_ns);
        self.sampled_steps = self.cycle;
        self.esc_op = true;
        self.frames_missed = 0;
        self.cycle = 0;
        Ok(BusInfo {
            n_axes: self.drives.len(),
            axes,
            drive_watchdog_ns: setup.drive_watchdog_cycles as u64 * self.cycle_ns,
        })
    }

    fn exchange(&mut self, outputs: &[AxisOutputs], inputs: &mut [AxisInputs]) -> BusHealth {
        self.cycle += 1;
        while let Some(&(at, fault)) = self.schedule.last() {
            if at > self.cycle {
                break;
            }
            self.schedule.pop();
            self.inject(fault);
        }
        let n = self.drives.len();
        let delivered = self.opened && !self.bus_lost && self.drop_cycles == 0;
        if self.drop_cycles > 0 {
            self.drop_cycles -= 1;
        }
        let late = delivered && self.late_cycles > 0;
        if late {
            self.late_cycles -= 1;
        }
        let same_frame = self.delay_cycles == 0;
        if delivered {
            self.frames_missed = 0;
            if !same_frame {
                // Before this cycle's step: the arm has made `cycle - 1` steps.
                self.sample(inputs, late, self.cycle - 1);
            }
            if self.esc_op {
                self.latch(&outputs[..n]);
            }
        } else {
            self.frames_missed = self.frames_missed.saturating_add(1);
            if self.frames_missed > self.watchdog_cycles {
                self.esc_op = false; // SyncManager watchdog: SubDevices fall back to SAFE-OP
            }
        }
        // Drives and mechanics advance one cycle.
        let dt = self.cycle_ns as f64 * 1e-9;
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
        if delivered && same_frame {
            self.sample(inputs, late, self.cycle);
        }
        BusHealth {
            working_counter_ok: delivered,
            all_op: self.esc_op && self.opened,
            lost_cycle: !delivered,
            late,
        }
    }

    fn period_ns(&self) -> u64 {
        self.cycle_ns
    }

    fn sample_time_ns(&self) -> Option<u64> {
        Some(self.opened_mono_ns + self.sampled_steps * self.cycle_ns)
    }

    fn shutdown(&mut self) -> Result<(), TransportShutdownError> {
        self.opened = false;
        self.esc_op = false;
        Ok(())
    }
}
