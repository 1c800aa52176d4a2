//! [`EthercatBus`]: the bridge's [`Transport`] on a real EtherCAT line, with `ethercrab` 0.7.1 as
//! the MainDevice — or on the in-repo SubDevice emulator ([`arm_ecat_emu`]) with the bridge's
//! CiA 402 [`DriveModel`](crate::drive::DriveModel) behind every emulated SubDevice.
//!
//! (Over 600 lines: the MainDevice's life cycle — PRE-OP SDO set-up, read-back, the cycle thread
//! and its hand-off, shutdown — is one state machine over one ethercrab handle.)
//!
//! [`Transport::open`] runs, in order:
//! 1. the link: a raw socket on the cabinet's NIC served by the bridge's own TX/RX thread
//!    ([`txrx`]; needs CAP_NET_RAW; without it the error says to run
//!    `setcap cap_net_raw,cap_net_admin+ep <binary>` or to give the service that capability),
//!    or the emulator attached in-process to `PduTx`/`PduRx`;
//! 2. discovery (INIT → PRE-OP, EEPROM read by `ethercrab`); the count must equal
//!    `expected_subdevices`;
//! 3. per drive, in PRE-OP, by SDO: the PDO mapping of the cabinet's layout into
//!    `rxpdo_index`/`txpdo_index` (sub 0 = 0, entries, sub 0 = n) and their assignment in
//!    0x1C12/0x1C13, read back; `0x6060 = 10` (CST), `0x6072` max torque, `0x6007`, `0x605A`,
//!    `0x605E`, read back with `0x6076` rated torque; 0x1C32/0x1C33 sync type and cycle time;
//!    the SyncManager watchdog (register 0x0420, in units of the divider 0x0400) set to
//!    `drive_watchdog_cycles` cycles and read back;
//! 4. DC SYNC0 at the cycle when every SubDevice supports distributed clocks and
//!    `distributed_clocks = true`;
//! 5. SAFE-OP → OP, with valid outputs (controlword 0, mode 10, torque 0) cycling until every
//!    SubDevice reports OP.
//!
//! [`Transport::exchange`] sends one LRW (plus the DC time FRMW and AL status reads) and checks
//! the working counter every cycle: each SubDevice must add 3 (inputs read + outputs written);
//! a different count, or no answer within `pdu_timeout_s` (≤ the cycle), is a lost cycle and
//! the inputs keep their previous values (the frame is released: a late answer is ignored); the
//! drive line counts `bus_loss_cycles` lost cycles in a row as a bus loss. Configuration frames
//! wait [`CONFIG_PDU_TIMEOUT_S`]. It does not allocate, lock (beyond `ethercrab`'s own PDI spin lock)
//! or log.
//!
//! # Examples
//!
//! ```no_run
//! use arm_bridge::cabinet::Cabinet;
//! use arm_bridge::emulated::RigidRotors;
//! use arm_bridge::transport::{ethercat::EthercatBus, Transport};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let cabinet = Cabinet::load("launch/cabinets/ethercat-emulated.toml")?;
//! let rotors = RigidRotors::new(&[0.5; 6], &[0.5; 6], &[0.0; 6]);
//! let mut bus = EthercatBus::emulated(&cabinet, "ethercat-emulated.toml", Box::new(rotors))?;
//! let info = bus.open(&arm_bridge::drives::bus_setup(&cabinet))?;
//! assert_eq!(info.n_axes, 6);
//! # Ok(()) }
//! ```

mod config;
mod drive_app;
#[cfg(test)]
mod tests;
pub mod txrx;

pub use config::{
    default_rx, default_tx, EmulatorAttachment, EthercatConfig, EthercatConfigError, PdoEntry,
    RxOffsets, TxOffsets, CONFIG_PDU_TIMEOUT_S,
};
pub use drive_app::{EmulatedArm, EmulatedDrive, SharedArm};

use crate::cabinet::Cabinet;
use crate::drive::DriveModel;
use crate::emulated::Mechanics;
use crate::transport::*;
use arm_ecat_emu::executor::block_on;
use arm_ecat_emu::runner::{self, EmulatorHandle};
use arm_ecat_emu::{AlState, EmulatedSegment, EscConfig};
use ethercrab::std::ethercat_now;
use ethercrab::subdevice_group::{DcConfiguration, HasDc, NoDc, Op};
use ethercrab::{
    DcSync, MainDevice, MainDeviceConfig, PduStorage, RegisterAddress, SubDeviceGroup, Timeouts,
};
use std::future::Future;
use std::pin::pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll, Wake, Waker};
use std::thread::{self, ThreadId};
use std::time::{Duration, Instant};

/// Most SubDevices on one line (a power of two, as ethercrab's group map needs; ≥ MAX_AXES).
const MAX_SUBDEVICES: usize = 8;
/// Largest process-data image of the group, bytes.
const PDI_LEN: usize = 512;
/// PDU frames in flight.
const MAX_FRAMES: usize = 16;
/// Bytes per PDU frame.
const MAX_PDU_DATA: usize = PduStorage::element_size(1100);

type Storage = PduStorage<MAX_FRAMES, MAX_PDU_DATA>;
type Lock = ethercrab::DefaultLock;

enum OpGroup {
    Dc(SubDeviceGroup<MAX_SUBDEVICES, PDI_LEN, Lock, Op, HasDc>),
    NoDc(SubDeviceGroup<MAX_SUBDEVICES, PDI_LEN, Lock, Op, NoDc>),
}

struct Unparker(thread::Thread);

impl Wake for Unparker {
    fn wake(self: Arc<Self>) {
        self.0.unpark();
    }
    fn wake_by_ref(self: &Arc<Self>) {
        self.0.unpark();
    }
}

/// Polls `future` on this thread with a prepared waker (no allocation) until it completes or
/// `deadline` passes; then it is dropped (ethercrab releases an in-flight frame on drop) and
/// `None` returned.
fn run_until<F: Future>(
    waker: &Waker,
    future: F,
    deadline: Instant,
    emulator: Option<&EmulatorHandle<EmulatedDrive>>,
) -> Option<F::Output> {
    let mut cx = Context::from_waker(waker);
    let mut future = pin!(future);
    // In-process this thread answers its own frames; the emulator's thread keeps off them.
    let _claim = emulator.map(|e| e.claim());
    loop {
        if let Poll::Ready(v) = future.as_mut().poll(&mut cx) {
            return Some(v);
        }
        // In-process, the frames are answered here rather than handed to the emulator's
        // thread and waited for (see `EmulatorHandle::serve_now`).
        if emulator.is_some_and(|e| e.serve_now()) {
            continue;
        }
        let now = Instant::now();
        if now >= deadline {
            return None;
        }
        thread::park_timeout(deadline - now);
    }
}

struct Link {
    md: &'static MainDevice<'static>,
    group: Option<OpGroup>,
    emulator: Option<EmulatorHandle<EmulatedDrive>>,
    expected_wkc: u16,
    waker: Option<(ThreadId, Waker)>,
    /// Every SubDevice was in OP at the last answered cycle.
    all_op: bool,
}

/// The EtherCAT transport; see the module doc.
pub struct EthercatBus {
    config: EthercatConfig,
    /// Emulator only: the arm (drives + mechanics) to put behind the emulated SubDevices.
    pending_arm: Option<SharedArm>,
    arm: Option<SharedArm>,
    /// Emulator only: `CLOCK_MONOTONIC` when the emulated arm made step 0, ns, and its steps.
    arm_epoch_ns: u64,
    arm_steps: Option<Arc<std::sync::atomic::AtomicU64>>,
    /// Emulator only: the sample time of the last answered frame's inputs, ns.
    arm_sample_ns: u64,
    link: Option<Link>,
    last_wkc: u16,
    /// On a NIC: the counters of the TX/RX thread.
    txrx: Option<Arc<txrx::TxRxCounters>>,
}

impl From<EthercatConfigError> for TransportOpenError {
    fn from(e: EthercatConfigError) -> Self {
        TransportOpenError::Other(e.to_string())
    }
}

/// The text of the error for a raw socket that cannot be opened.
pub fn interface_error(interface: &str, e: &std::io::Error) -> TransportOpenError {
    let reason = if e.kind() == std::io::ErrorKind::PermissionDenied
        || e.raw_os_error() == Some(libc_eperm())
    {
        format!(
            "raw EtherCAT sockets need CAP_NET_RAW ({e}); grant it to the binary once with \
             `sudo setcap cap_net_raw,cap_net_admin+ep <path of the arm-bridge binary>`, or run \
             the bridge as a service with `AmbientCapabilities=CAP_NET_RAW CAP_NET_ADMIN`"
        )
    } else if e.kind() == std::io::ErrorKind::NotFound || e.raw_os_error() == Some(19) {
        format!("no such network interface ({e}); list them with `ip link`")
    } else {
        e.to_string()
    };
    TransportOpenError::Interface {
        interface: interface.to_string(),
        reason,
    }
}

fn libc_eperm() -> i32 {
    1
}

fn sdo_err(
    axis: usize,
    index: u16,
    sub: u8,
) -> impl Fn(ethercrab::error::Error) -> TransportOpenError {
    move |e| TransportOpenError::Sdo {
        axis,
        index,
        sub,
        reason: e.to_string(),
    }
}

fn state_err(state: &'static str) -> impl Fn(ethercrab::error::Error) -> TransportOpenError {
    move |e| TransportOpenError::State {
        state,
        reason: e.to_string(),
    }
}

/// The emulated drives of `cabinet` (one CiA 402 [`DriveModel`] per `[[axis]]`, with the
/// cabinet's units, torque limits and `drive_watchdog_cycles`) in front of `mech`: the arm the
/// in-process emulator and the `arm-ecat-emu` process put behind their SubDevices.
pub fn emulated_arm(cabinet: &Cabinet, mech: Box<dyn Mechanics>) -> SharedArm {
    let drives = cabinet
        .axes
        .iter()
        // The same drives as the emulated bus's (and the cabinet simulator's).
        .map(|a| {
            let brake_s = cabinet.enable.brake_release_s;
            DriveModel::new(crate::emulated::drive_params(cabinet, a, brake_s))
        })
        .collect();
    Arc::new(Mutex::new(EmulatedArm::new(
        drives,
        mech,
        cabinet.cycle_time_s,
    )))
}

/// The `n` emulated SubDevices of `arm` in line order: each ESC's identity (name `ARM-CIA402`,
/// product code 0x402, serial 1000 + k) with drive `k` behind it.
pub fn emulated_subdevices(arm: &SharedArm, n: usize) -> Vec<(EscConfig, EmulatedDrive)> {
    (0..n)
        .map(|k| {
            let esc = EscConfig {
                name: "ARM-CIA402".into(),
                description: format!("rbf-arm emulated CiA 402 drive {k}"),
                product_code: 0x0000_0402,
                serial: 1000 + k as u32,
                ..EscConfig::default()
            };
            (esc, EmulatedDrive::new(k, n, Arc::clone(arm)))
        })
        .collect()
}

impl EthercatBus {
    /// The transport for a real line on the cabinet's NIC (`transport.kind = "ethercat"`).
    pub fn new(cabinet: &Cabinet, origin: &str) -> Result<Self, EthercatConfigError> {
        let config = EthercatConfig::from_cabinet(cabinet, origin)?;
        Ok(EthercatBus {
            config,
            pending_arm: None,
            arm: None,
            arm_epoch_ns: 0,
            arm_steps: None,
            arm_sample_ns: 0,
            link: None,
            last_wkc: 0,
            txrx: None,
        })
    }

    /// The transport on the in-repo SubDevice emulator, attached in-process: one emulated
    /// CiA 402 SubDevice per `[[axis]]` (the bridge's drive model with the cabinet's units),
    /// `mech` behind them.
    pub fn emulated(
        cabinet: &Cabinet,
        origin: &str,
        mech: Box<dyn Mechanics>,
    ) -> Result<Self, EthercatConfigError> {
        let mut bus = Self::new(cabinet, origin)?;
        bus.config.emulator = Some(EmulatorAttachment::InProcess);
        bus.pending_arm = Some(emulated_arm(cabinet, mech));
        Ok(bus)
    }

    /// The transport a `kind = "ethercat"` cabinet asks for: on the in-repo emulator when
    /// `transport.options.emulator` is set (then `mech()` builds the arm behind the emulated
    /// drives), else on the NIC. This is the one call the bridge's `make_transport` needs.
    pub fn from_cabinet(
        cabinet: &Cabinet,
        origin: &str,
        mech: impl FnOnce() -> Result<Box<dyn Mechanics>, String>,
    ) -> Result<Self, TransportOpenError> {
        let config = EthercatConfig::from_cabinet(cabinet, origin)?;
        if config.emulator.is_some() {
            let mech = mech().map_err(TransportOpenError::Other)?;
            Ok(Self::emulated(cabinet, origin, mech)?)
        } else {
            Ok(Self::new(cabinet, origin)?)
        }
    }

    /// The validated settings.
    pub fn config(&self) -> &EthercatConfig {
        &self.config
    }

    /// The working counter of the last cycle.
    pub fn last_working_counter(&self) -> u16 {
        self.last_wkc
    }

    /// The working counter a healthy cycle returns (3 per SubDevice).
    pub fn expected_working_counter(&self) -> Option<u16> {
        self.link.as_ref().map(|l| l.expected_wkc)
    }

    /// On a NIC: the counters of the TX/RX thread (frames sent, refused late answers).
    pub fn txrx_counters(&self) -> Option<&txrx::TxRxCounters> {
        self.txrx.as_deref()
    }

    /// Emulator only: the emulated arm (drives and mechanics).
    pub fn emulated_arm(&self) -> Option<&SharedArm> {
        self.arm.as_ref()
    }

    /// Emulator only: cuts (`false`) or restores the cable between MainDevice and the line.
    pub fn set_emulated_link(&self, up: bool) {
        if let Some(e) = self.link.as_ref().and_then(|l| l.emulator.as_ref()) {
            e.set_link(up);
        }
    }

    /// Emulator only: the emulator swallows the next `n` frames unanswered (a lost frame each:
    /// the cycle times out after `pdu_timeout_s`).
    pub fn drop_emulated_frames(&self, n: u32) {
        if let Some(e) = self.link.as_ref().and_then(|l| l.emulator.as_ref()) {
            e.drop_frames(n);
        }
    }

    /// Emulator only: breaks the line after the first `n` SubDevices (`None` repairs it); the
    /// working counter then counts only those.
    pub fn break_emulated_line_after(&self, n: Option<usize>) {
        if let Some(e) = self.link.as_ref().and_then(|l| l.emulator.as_ref()) {
            e.with_segment(|s| s.break_line_after(n));
        }
    }

    /// Emulator only: the AL state, error flag and AL status code of every SubDevice, as the
    /// emulated ESCs hold them.
    pub fn emulated_al_states(&self) -> Vec<(AlState, bool, u16)> {
        self.link
            .as_ref()
            .and_then(|l| l.emulator.as_ref())
            .map(|e| {
                e.with_segment(|s| {
                    s.escs()
                        .iter()
                        .map(|x| (x.al_state(), x.al_error(), x.al_status_code()))
                        .collect()
                })
            })
            .unwrap_or_default()
    }

    fn start_link(
        &mut self,
    ) -> Result<
        (
            &'static MainDevice<'static>,
            Option<EmulatorHandle<EmulatedDrive>>,
        ),
        TransportOpenError,
    > {
        let c = &self.config;
        // One PDU storage per open: 'static as ethercrab requires (a few tens of KiB).
        let storage: &'static Storage = Box::leak(Box::new(Storage::new()));
        let (tx, rx, pdu_loop) = storage
            .try_split()
            .map_err(|_| TransportOpenError::Other("PDU storage already split".into()))?;
        let emulator = match c.emulator {
            Some(EmulatorAttachment::InProcess) => {
                let arm = self.pending_arm.take().or_else(|| self.arm.clone()).ok_or_else(|| {
                    TransportOpenError::Other(
                        "the emulator needs the arm's mechanics: build the bus with EthercatBus::emulated"
                            .into(),
                    )
                })?;
                let segment =
                    EmulatedSegment::new(emulated_subdevices(&arm, c.expected_subdevices));
                self.arm = Some(arm);
                Some(runner::spawn_in_process(segment, tx, rx).map_err(|e| {
                    TransportOpenError::Other(format!("cannot start the emulator thread: {e}"))
                })?)
            }
            None => {
                // The TX/RX thread waits on the socket for the cycle thread: same CPUs, one
                // priority above (txrx.rs says why it is not ethercrab's own task).
                let rt = arm_runtime::realtime::ThreadRt::from_env()
                    .unwrap_or_default()
                    .raised(1);
                self.txrx = Some(txrx::spawn(&c.interface, tx, rx, rt)?);
                None
            }
        };
        // Configuration frames wait CONFIG_PDU_TIMEOUT_S; the cyclic exchange has its own
        // deadline, `pdu_timeout_s` (≤ the cycle), in `exchange`.
        let pdu = Duration::from_secs_f64(CONFIG_PDU_TIMEOUT_S.max(c.pdu_timeout_s));
        let md: &'static MainDevice<'static> = Box::leak(Box::new(MainDevice::new(
            pdu_loop,
            Timeouts {
                state_transition: Duration::from_secs(5),
                pdu,
                eeprom: Duration::from_millis(50),
                wait_loop_delay: Duration::from_micros(200),
                mailbox_echo: Duration::from_millis(100),
                mailbox_response: Duration::from_millis(1000),
            },
            MainDeviceConfig {
                dc_static_sync_iterations: 1000,
                ..MainDeviceConfig::default()
            },
        )));
        Ok((md, emulator))
    }

    async fn configure(
        &self,
        md: &'static MainDevice<'static>,
        setup: &BusSetup,
    ) -> Result<(OpGroup, BusInfo, u16), TransportOpenError> {
        let c = &self.config;
        let mut group = md
            .init_single_group::<MAX_SUBDEVICES, PDI_LEN>(ethercat_now)
            .await
            .map_err(state_err("PRE-OP"))?;
        if group.len() != c.expected_subdevices || group.len() != setup.axes.len() {
            return Err(TransportOpenError::AxisCount {
                expected: c.expected_subdevices,
                found: group.len(),
            });
        }
        let cycle_ns = setup.cycle_ns;
        let mut axes = Vec::with_capacity(group.len());
        let mut watchdog_ns = u64::MAX;
        let mut all_dc = true;
        for (k, sd) in group.iter(md).enumerate() {
            let s = &setup.axes[k];
            all_dc &= sd.dc_support().any();
            // PDO mapping and assignment, CiA 301 order.
            for (assign, pdo, entries) in [
                (0x1c12u16, c.rxpdo_index, &c.rxpdo),
                (0x1c13u16, c.txpdo_index, &c.txpdo),
            ] {
                sd.sdo_write(assign, 0, 0u8)
                    .await
                    .map_err(sdo_err(k, assign, 0))?;
                sd.sdo_write(pdo, 0, 0u8)
                    .await
                    .map_err(sdo_err(k, pdo, 0))?;
                for (i, e) in entries.iter().enumerate() {
                    let sub = (i + 1) as u8;
                    sd.sdo_write(pdo, sub, e.mapping_word())
                        .await
                        .map_err(sdo_err(k, pdo, sub))?;
                }
                sd.sdo_write(pdo, 0, entries.len() as u8)
                    .await
                    .map_err(sdo_err(k, pdo, 0))?;
                sd.sdo_write(assign, 1, pdo)
                    .await
                    .map_err(sdo_err(k, assign, 1))?;
                sd.sdo_write(assign, 0, 1u8)
                    .await
                    .map_err(sdo_err(k, assign, 0))?;
                let back: u16 = sd
                    .sdo_read(assign, 1)
                    .await
                    .map_err(sdo_err(k, assign, 1))?;
                let count: u8 = sd.sdo_read(pdo, 0).await.map_err(sdo_err(k, pdo, 0))?;
                if back != pdo || usize::from(count) != entries.len() {
                    return Err(TransportOpenError::Sdo {
                        axis: k,
                        index: pdo,
                        sub: 0,
                        reason: format!(
                            "mapping read back as 0x{back:04X} with {count} entries, wrote 0x{pdo:04X} with {}",
                            entries.len()
                        ),
                    });
                }
            }
            sd.sdo_write(OBJ_MODE_OF_OPERATION, 0, s.mode_of_operation)
                .await
                .map_err(sdo_err(k, OBJ_MODE_OF_OPERATION, 0))?;
            sd.sdo_write(OBJ_MAX_TORQUE, 0, s.max_torque_permille)
                .await
                .map_err(sdo_err(k, OBJ_MAX_TORQUE, 0))?;
            sd.sdo_write(OBJ_ABORT_CONNECTION_OPTION, 0, s.abort_connection_option)
                .await
                .map_err(sdo_err(k, OBJ_ABORT_CONNECTION_OPTION, 0))?;
            sd.sdo_write(OBJ_QUICK_STOP_OPTION, 0, s.quick_stop_option)
                .await
                .map_err(sdo_err(k, OBJ_QUICK_STOP_OPTION, 0))?;
            sd.sdo_write(OBJ_FAULT_REACTION_OPTION, 0, s.fault_reaction_option)
                .await
                .map_err(sdo_err(k, OBJ_FAULT_REACTION_OPTION, 0))?;
            let reactions = [
                (OBJ_ABORT_CONNECTION_OPTION, s.abort_connection_option),
                (OBJ_QUICK_STOP_OPTION, s.quick_stop_option),
                (OBJ_FAULT_REACTION_OPTION, s.fault_reaction_option),
            ];
            for (index, want) in reactions {
                let got: i16 = sd.sdo_read(index, 0).await.map_err(sdo_err(k, index, 0))?;
                if got != want {
                    return Err(TransportOpenError::Sdo {
                        axis: k,
                        index,
                        sub: 0,
                        reason: format!("read back {got}, wrote {want}"),
                    });
                }
            }
            let rated: u32 =
                sd.sdo_read(OBJ_RATED_TORQUE, 0)
                    .await
                    .map_err(sdo_err(k, OBJ_RATED_TORQUE, 0))?;
            let max: u16 =
                sd.sdo_read(OBJ_MAX_TORQUE, 0)
                    .await
                    .map_err(sdo_err(k, OBJ_MAX_TORQUE, 0))?;
            let mode: u8 = sd
                .sdo_read(OBJ_MODE_OF_OPERATION, 0)
                .await
                .map_err(sdo_err(k, OBJ_MODE_OF_OPERATION, 0))?;
            axes.push(AxisReadback {
                rated_torque_mnm: rated,
                max_torque_permille: max,
                mode_of_operation: mode as i8,
            });
            // Sync manager parameters: SM2-synchronous, or DC SYNC0 when used.
            let sync_type: u16 = if c.distributed_clocks && sd.dc_support().any() {
                2
            } else {
                1
            };
            for index in [0x1c32u16, 0x1c33] {
                sd.sdo_write(index, 1, sync_type)
                    .await
                    .map_err(sdo_err(k, index, 1))?;
                sd.sdo_write(index, 2, cycle_ns.min(u64::from(u32::MAX)) as u32)
                    .await
                    .map_err(sdo_err(k, index, 2))?;
            }
            // The drive-side communication watchdog: SM watchdog in divider units.
            let divider: u16 = sd
                .register_read(RegisterAddress::WatchdogDivider)
                .await
                .map_err(sdo_err(k, RegisterAddress::WatchdogDivider as u16, 0))?;
            let unit_ns = (u64::from(divider) + 2) * 40;
            let want_ns = u64::from(setup.drive_watchdog_cycles) * cycle_ns;
            let units = want_ns.div_ceil(unit_ns).clamp(1, u64::from(u16::MAX)) as u16;
            sd.register_write(RegisterAddress::SyncManagerWatchdog, units)
                .await
                .map_err(sdo_err(k, RegisterAddress::SyncManagerWatchdog as u16, 0))?;
            let back: u16 = sd
                .register_read(RegisterAddress::SyncManagerWatchdog)
                .await
                .map_err(sdo_err(k, RegisterAddress::SyncManagerWatchdog as u16, 0))?;
            if back != units {
                return Err(TransportOpenError::Sdo {
                    axis: k,
                    index: RegisterAddress::SyncManagerWatchdog as u16,
                    sub: 0,
                    reason: format!("SM watchdog read back {back}, wrote {units}"),
                });
            }
            watchdog_ns = watchdog_ns.min(u64::from(back) * unit_ns);
        }
        let use_dc = c.distributed_clocks && all_dc;
        let (group, wkc) = if use_dc {
            for mut sd in group.iter_mut(md) {
                sd.set_dc_sync(DcSync::Sync0);
            }
            let g = group
                .into_pre_op_pdi(md)
                .await
                .map_err(state_err("PRE-OP"))?;
            let g = g
                .configure_dc_sync(
                    md,
                    DcConfiguration {
                        start_delay: Duration::from_millis(10),
                        sync0_period: Duration::from_nanos(cycle_ns),
                        sync0_shift: Duration::ZERO,
                    },
                )
                .await
                .map_err(state_err("PRE-OP (DC SYNC0)"))?;
            let g = g.into_safe_op(md).await.map_err(state_err("SAFE-OP"))?;
            let wkc = Self::expected_wkc(
                g.iter(md)
                    .map(|s| (s.inputs_raw().len(), s.outputs_raw().len())),
            );
            for sd in g.iter(md) {
                self.prime_outputs(&mut sd.outputs_raw_mut());
            }
            let g = g.request_into_op(md).await.map_err(state_err("OP"))?;
            let deadline = Instant::now() + Duration::from_secs(5);
            loop {
                let r = g.tx_rx_dc(md).await.map_err(state_err("OP"))?;
                if r.all_op() {
                    break;
                }
                if Instant::now() > deadline {
                    return Err(TransportOpenError::State {
                        state: "OP",
                        reason: format!("SubDevices still in {:?}", r.subdevice_states),
                    });
                }
            }
            (OpGroup::Dc(g), wkc)
        } else {
            let g = group
                .into_pre_op_pdi(md)
                .await
                .map_err(state_err("PRE-OP"))?;
            let g = g.into_safe_op(md).await.map_err(state_err("SAFE-OP"))?;
            let wkc = Self::expected_wkc(
                g.iter(md)
                    .map(|s| (s.inputs_raw().len(), s.outputs_raw().len())),
            );
            for sd in g.iter(md) {
                self.prime_outputs(&mut sd.outputs_raw_mut());
            }
            let g = g.request_into_op(md).await.map_err(state_err("OP"))?;
            let deadline = Instant::now() + Duration::from_secs(5);
            loop {
                let r = g.tx_rx(md).await.map_err(state_err("OP"))?;
                if r.all_op() {
                    break;
                }
                if Instant::now() > deadline {
                    return Err(TransportOpenError::State {
                        state: "OP",
                        reason: format!("SubDevices still in {:?}", r.subdevice_states),
                    });
                }
            }
            (OpGroup::NoDc(g), wkc)
        };
        let info = BusInfo {
            n_axes: axes.len(),
            axes,
            drive_watchdog_ns: watchdog_ns,
        };
        Ok((group, info, wkc))
    }

    fn expected_wkc(images: impl Iterator<Item = (usize, usize)>) -> u16 {
        images
            .map(|(i, o)| u16::from(i > 0) + 2 * u16::from(o > 0))
            .sum()
    }

    /// Valid, safe outputs before OP: disable voltage, CST, zero torque.
    fn prime_outputs(&self, img: &mut [u8]) {
        let safe = AxisOutputs {
            controlword: 0,
            mode_of_operation: MODE_CST,
            target_torque: 0,
        };
        if img.len() >= self.config.rx.len {
            self.config.rx.encode(&safe, img);
        }
    }
}

impl Transport for EthercatBus {
    fn open(&mut self, setup: &BusSetup) -> Result<BusInfo, TransportOpenError> {
        if setup.axes.len() != self.config.expected_subdevices {
            return Err(TransportOpenError::AxisCount {
                expected: self.config.expected_subdevices,
                found: setup.axes.len(),
            });
        }
        let (md, emulator) = self.start_link()?;
        let (group, info, wkc) = block_on(self.configure(md, setup))?;
        tracing::info!(
            subdevices = info.n_axes,
            working_counter = wkc,
            watchdog_ns = info.drive_watchdog_ns,
            dc = matches!(group, OpGroup::Dc(_)),
            "EtherCAT line in OP"
        );
        self.link = Some(Link {
            md,
            group: Some(group),
            emulator,
            expected_wkc: wkc,
            waker: None,
            all_op: true,
        });
        if let Some(arm) = &self.arm {
            let counter = arm.lock().unwrap_or_else(|p| p.into_inner()).step_counter();
            let steps = counter.load(std::sync::atomic::Ordering::Acquire);
            self.arm_epoch_ns =
                arm_interfaces::clock::monotonic_ns().saturating_sub(steps * self.config.cycle_ns);
            self.arm_steps = Some(counter);
            self.arm_sample_ns = self.arm_epoch_ns + steps.saturating_sub(1) * self.config.cycle_ns;
        }
        Ok(info)
    }

    fn exchange(&mut self, outputs: &[AxisOutputs], inputs: &mut [AxisInputs]) -> BusHealth {
        let Some(link) = self.link.as_mut() else {
            return BusHealth {
                working_counter_ok: false,
                all_op: false,
                lost_cycle: true,
                late: false,
            };
        };
        // A frame that did not come back says nothing about the SubDevices' states: they keep
        // the last answered one (so one lost frame is a lost cycle, not a bus loss; the drive
        // line counts `bus_loss_cycles` of them in a row).
        let lost = BusHealth {
            working_counter_ok: false,
            all_op: link.all_op,
            lost_cycle: true,
            late: false,
        };
        let md = link.md;
        let me = thread::current().id();
        if link.waker.as_ref().is_none_or(|(id, _)| *id != me) {
            // Once per thread: the waker that unparks the cycle thread.
            link.waker = Some((me, Waker::from(Arc::new(Unparker(thread::current())))));
        }
        let Some((_, waker)) = link.waker.as_ref() else {
            return lost;
        };
        let emulator = link.emulator.as_ref();
        let rx = self.config.rx;
        let tx = self.config.tx;
        let deadline = Instant::now() + Duration::from_nanos(self.config.pdu_timeout_ns());
        macro_rules! cycle {
            ($g:expr, $txrx:ident) => {{
                let g = $g;
                for (k, sd) in g.iter(md).enumerate().take(outputs.len()) {
                    let mut img = sd.outputs_raw_mut();
                    if img.len() >= rx.len {
                        rx.encode(&outputs[k], &mut img);
                    }
                }
                match run_until(waker, g.$txrx(md), deadline, emulator) {
                    Some(Ok(r)) => {
                        let wkc = r.working_counter;
                        let all_op = r.all_op();
                        if wkc == link.expected_wkc {
                            for (k, sd) in g.iter(md).enumerate().take(inputs.len()) {
                                let img = sd.inputs_raw();
                                if img.len() >= tx.len {
                                    inputs[k] = tx.decode(&img);
                                }
                            }
                        }
                        Some((wkc, all_op))
                    }
                    Some(Err(_)) | None => None,
                }
            }};
        }
        let result = match link.group.as_ref() {
            Some(OpGroup::Dc(g)) => cycle!(g, tx_rx_dc),
            Some(OpGroup::NoDc(g)) => cycle!(g, tx_rx),
            None => None,
        };
        let Some((wkc, all_op)) = result else {
            self.last_wkc = 0;
            return lost;
        };
        self.last_wkc = wkc;
        link.all_op = all_op;
        let wkc_ok = wkc == link.expected_wkc;
        if wkc_ok {
            // The emulated arm steps on this frame's outputs; its inputs are a step older.
            if let Some(steps) = &self.arm_steps {
                let steps = steps.load(std::sync::atomic::Ordering::Acquire);
                self.arm_sample_ns =
                    self.arm_epoch_ns + steps.saturating_sub(1) * self.config.cycle_ns;
            }
        }
        BusHealth {
            working_counter_ok: wkc_ok,
            all_op,
            lost_cycle: !wkc_ok,
            // An answer within the PDU timeout (at most the cycle) carries the inputs the drives
            // sampled for this frame, however late this thread then runs: never `late` (a
            // cycle thread that overran is the shell's missed cycle).
            late: false,
        }
    }

    fn period_ns(&self) -> u64 {
        self.config.cycle_ns
    }

    /// On a real line the read time (`None`). On the in-process emulator, the emulated arm's
    /// own clock at the last answered frame: the arm steps once per delivered cycle, and a
    /// frame reads the inputs sampled one step before; a lost frame's stale inputs keep their
    /// stamp.
    fn sample_time_ns(&self) -> Option<u64> {
        self.arm_steps.as_ref().map(|_| self.arm_sample_ns)
    }

    fn shutdown(&mut self) -> Result<(), TransportShutdownError> {
        let Some(mut link) = self.link.take() else {
            return Ok(());
        };
        let md = link.md;
        let err = |e: ethercrab::error::Error| TransportShutdownError {
            reason: e.to_string(),
        };
        let result = match link.group.take() {
            Some(OpGroup::Dc(g)) => block_on(async {
                let g = g.into_safe_op(md).await.map_err(err)?;
                let g = g.into_pre_op(md).await.map_err(err)?;
                g.into_init(md).await.map_err(err).map(|_| ())
            }),
            Some(OpGroup::NoDc(g)) => block_on(async {
                let g = g.into_safe_op(md).await.map_err(err)?;
                let g = g.into_pre_op(md).await.map_err(err)?;
                g.into_init(md).await.map_err(err).map(|_| ())
            }),
            None => Ok(()),
        };
        if let Some(e) = link.emulator.take() {
            e.stop();
        }
        if let Some(c) = &self.txrx {
            use std::sync::atomic::Ordering::Relaxed;
            tracing::info!(
                sent = c.sent_frames.load(Relaxed),
                send_errors = c.send_errors.load(Relaxed),
                refused_late_or_foreign = c.refused_frames.load(Relaxed),
                "EtherCAT frames on {}",
                self.config.interface
            );
        }
        result
    }
}
