//! The EtherCAT settings of a cabinet file: `[transport]` with `kind = "ethercat"` and its
//! `[transport.options]` table (PDO layout, distributed clocks, timeouts, emulator), validated
//! before anything touches the bus.
//!
//! ```toml
//! [transport]
//! kind = "ethercat"
//! interface = "enp3s0"           # the MainDevice's NIC
//! expected_subdevices = 6
//! [transport.options]
//! # emulator = "in-process"      # the in-repo SubDevice emulator instead of the NIC
//! distributed_clocks = true      # SYNC0 at the cycle where every SubDevice supports DC
//! pdu_timeout_s = 0.001          # a cyclic frame not back within this is a lost cycle
//!                                # (≤ cycle_time_s; default: the cycle time)
//! rxpdo_index = 0x1600           # the RxPDO mapping object written in PRE-OP
//! txpdo_index = 0x1A00
//! rxpdo = [ { index = 0x6040, bits = 16 }, { index = 0x6060, bits = 8 }, { index = 0x6071, bits = 16 } ]
//! txpdo = [ { index = 0x6041, bits = 16 }, { index = 0x6061, bits = 8 }, { index = 0x6064, bits = 32 },
//!           { index = 0x606C, bits = 32 }, { index = 0x6077, bits = 16 }, { index = 0x603F, bits = 16 } ]
//! ```
//!
//! The layout must map exactly the bridge's process image (see [`crate::transport`]): every
//! object once, with its CiA 402 size, sub-index 0; padding entries (`index = 0`) of whole bytes
//! are allowed. Read the drive's ESI file for what it can map.

use crate::cabinet::{Cabinet, TransportKind};
use crate::transport::*;
use serde::Deserialize;

/// How long a configuration frame (discovery, SDO, state change, register read) may take, s:
/// generous, as these run once at start-up and a lost one only fails the start.
pub const CONFIG_PDU_TIMEOUT_S: f64 = 0.1;

/// Why the EtherCAT settings of a cabinet were refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{origin}: field '{field}': {reason}")]
pub struct EthercatConfigError {
    /// The cabinet file (or `<string>`).
    pub origin: String,
    /// The field, e.g. `transport.options.rxpdo[2].bits`.
    pub field: String,
    /// What is wrong, quoting the value.
    pub reason: String,
}

/// One PDO mapping entry in the cabinet file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdoEntry {
    /// Object index (0 for padding).
    pub index: u16,
    /// Sub-index (default 0).
    #[serde(default)]
    pub sub: u8,
    /// Size in bits.
    pub bits: u8,
}

impl PdoEntry {
    /// The 32-bit mapping word written to 0x16xx/0x1Axx (index << 16 | sub << 8 | bits).
    pub fn mapping_word(&self) -> u32 {
        (u32::from(self.index) << 16) | (u32::from(self.sub) << 8) | u32::from(self.bits)
    }
}

/// Where the in-repo SubDevice emulator is attached instead of a NIC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum EmulatorAttachment {
    /// In-process through ethercrab's `PduTx`/`PduRx` (no privileges).
    #[serde(rename = "in-process")]
    InProcess,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOptions {
    #[serde(default)]
    emulator: Option<EmulatorAttachment>,
    #[serde(default = "yes")]
    distributed_clocks: bool,
    #[serde(default)]
    pdu_timeout_s: Option<f64>,
    #[serde(default = "default_rx_index")]
    rxpdo_index: u16,
    #[serde(default = "default_tx_index")]
    txpdo_index: u16,
    #[serde(default = "default_rx")]
    rxpdo: Vec<PdoEntry>,
    #[serde(default = "default_tx")]
    txpdo: Vec<PdoEntry>,
}

fn yes() -> bool {
    true
}
fn default_rx_index() -> u16 {
    0x1600
}
fn default_tx_index() -> u16 {
    0x1a00
}
fn e(index: u16, bits: u8) -> PdoEntry {
    PdoEntry {
        index,
        sub: 0,
        bits,
    }
}
/// The default RxPDO layout: controlword, mode of operation, target torque.
pub fn default_rx() -> Vec<PdoEntry> {
    vec![
        e(OBJ_CONTROLWORD, 16),
        e(OBJ_MODE_OF_OPERATION, 8),
        e(OBJ_TARGET_TORQUE, 16),
    ]
}
/// The default TxPDO layout: statusword, mode display, position, velocity, torque, error code.
pub fn default_tx() -> Vec<PdoEntry> {
    vec![
        e(OBJ_STATUSWORD, 16),
        e(OBJ_MODE_DISPLAY, 8),
        e(OBJ_POSITION_ACTUAL, 32),
        e(OBJ_VELOCITY_ACTUAL, 32),
        e(OBJ_TORQUE_ACTUAL, 16),
        e(OBJ_ERROR_CODE, 16),
    ]
}

/// Byte offsets of the outputs in one SubDevice's RxPDO image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RxOffsets {
    /// 0x6040.
    pub controlword: usize,
    /// 0x6060.
    pub mode_of_operation: usize,
    /// 0x6071.
    pub target_torque: usize,
    /// Image size, bytes.
    pub len: usize,
}

/// Byte offsets of the inputs in one SubDevice's TxPDO image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TxOffsets {
    /// 0x6041.
    pub statusword: usize,
    /// 0x6061.
    pub mode_display: usize,
    /// 0x6064.
    pub position_actual: usize,
    /// 0x606C.
    pub velocity_actual: usize,
    /// 0x6077.
    pub torque_actual: usize,
    /// 0x603F.
    pub error_code: usize,
    /// Image size, bytes.
    pub len: usize,
}

/// The validated EtherCAT settings.
#[derive(Debug, Clone, PartialEq)]
pub struct EthercatConfig {
    /// The MainDevice's network interface.
    pub interface: String,
    /// SubDevices that must answer (= axes).
    pub expected_subdevices: usize,
    /// Bus cycle, ns.
    pub cycle_ns: u64,
    /// The in-repo emulator instead of the NIC.
    pub emulator: Option<EmulatorAttachment>,
    /// Configure DC SYNC0 at the cycle where every SubDevice supports DC.
    pub distributed_clocks: bool,
    /// A cyclic frame not back within this is a lost cycle, s (≤ the cycle time; default the
    /// cycle time). Configuration frames (SDO, state changes) wait [`CONFIG_PDU_TIMEOUT_S`].
    pub pdu_timeout_s: f64,
    /// RxPDO mapping object (0x1600–0x17FF).
    pub rxpdo_index: u16,
    /// TxPDO mapping object (0x1A00–0x1BFF).
    pub txpdo_index: u16,
    /// RxPDO entries, in image order.
    pub rxpdo: Vec<PdoEntry>,
    /// TxPDO entries, in image order.
    pub txpdo: Vec<PdoEntry>,
    /// Offsets of the outputs.
    pub rx: RxOffsets,
    /// Offsets of the inputs.
    pub tx: TxOffsets,
}

const RX_OBJECTS: [(u16, u8, &str); 3] = [
    (OBJ_CONTROLWORD, 16, "controlword"),
    (OBJ_MODE_OF_OPERATION, 8, "mode of operation"),
    (OBJ_TARGET_TORQUE, 16, "target torque"),
];
const TX_OBJECTS: [(u16, u8, &str); 6] = [
    (OBJ_STATUSWORD, 16, "statusword"),
    (OBJ_MODE_DISPLAY, 8, "mode of operation display"),
    (OBJ_POSITION_ACTUAL, 32, "position actual value"),
    (OBJ_VELOCITY_ACTUAL, 32, "velocity actual value"),
    (OBJ_TORQUE_ACTUAL, 16, "torque actual value"),
    (OBJ_ERROR_CODE, 16, "error code"),
];

fn offsets(
    entries: &[PdoEntry],
    objects: &[(u16, u8, &str)],
    key: &str,
    bad: &dyn Fn(String, String) -> EthercatConfigError,
) -> Result<(Vec<usize>, usize), EthercatConfigError> {
    let mut found: Vec<Option<usize>> = vec![None; objects.len()];
    let mut offset = 0usize;
    for (i, en) in entries.iter().enumerate() {
        let field = format!("transport.options.{key}[{i}]");
        if en.bits == 0 || en.bits % 8 != 0 {
            return Err(bad(
                format!("{field}.bits"),
                format!("{} bits is not a whole number of bytes", en.bits),
            ));
        }
        if en.index == 0 {
            offset += usize::from(en.bits / 8);
            continue;
        }
        let Some(k) = objects.iter().position(|o| o.0 == en.index) else {
            let known: Vec<String> = objects.iter().map(|o| format!("0x{:04X}", o.0)).collect();
            return Err(bad(
                format!("{field}.index"),
                format!(
                    "0x{:04X} is not part of the bridge's {key} image (expected {} or padding 0)",
                    en.index,
                    known.join(", ")
                ),
            ));
        };
        let (index, bits, name) = objects[k];
        if en.sub != 0 {
            return Err(bad(
                format!("{field}.sub"),
                format!("{name} 0x{index:04X} has sub-index 0, got {}", en.sub),
            ));
        }
        if en.bits != bits {
            return Err(bad(
                format!("{field}.bits"),
                format!("{name} 0x{index:04X} is {bits} bits, got {}", en.bits),
            ));
        }
        if found[k].is_some() {
            return Err(bad(field, format!("{name} 0x{index:04X} is mapped twice")));
        }
        found[k] = Some(offset);
        offset += usize::from(bits / 8);
    }
    let mut out = Vec::with_capacity(objects.len());
    for (k, f) in found.iter().enumerate() {
        match f {
            Some(o) => out.push(*o),
            None => {
                let (index, _, name) = objects[k];
                return Err(bad(
                    format!("transport.options.{key}"),
                    format!("{name} 0x{index:04X} is missing from the layout"),
                ));
            }
        }
    }
    Ok((out, offset))
}

impl EthercatConfig {
    /// Reads and validates the EtherCAT settings of `cabinet` (`origin` names the file in
    /// errors).
    pub fn from_cabinet(cabinet: &Cabinet, origin: &str) -> Result<Self, EthercatConfigError> {
        let bad = |field: String, reason: String| EthercatConfigError {
            origin: origin.to_string(),
            field,
            reason,
        };
        let t = &cabinet.transport;
        if t.kind != TransportKind::Ethercat {
            return Err(bad(
                "transport.kind".into(),
                format!("{:?} is not \"ethercat\"", t.kind).to_lowercase(),
            ));
        }
        let interface = t
            .interface
            .clone()
            .filter(|i| !i.trim().is_empty())
            .ok_or_else(|| bad("transport.interface".into(), "required".into()))?;
        let expected = t
            .expected_subdevices
            .ok_or_else(|| bad("transport.expected_subdevices".into(), "required".into()))?;
        if expected != cabinet.n() {
            return Err(bad(
                "transport.expected_subdevices".into(),
                format!(
                    "{expected} does not match the {} [[axis]] entries",
                    cabinet.n()
                ),
            ));
        }
        let raw: RawOptions =
            toml::Value::Table(t.options.clone())
                .try_into()
                .map_err(|e: toml::de::Error| {
                    bad("transport.options".into(), e.message().to_string())
                })?;
        let cycle_s = cabinet.cycle_time_s;
        let pdu_timeout_s = raw.pdu_timeout_s.unwrap_or(cycle_s);
        if !(pdu_timeout_s.is_finite() && pdu_timeout_s > 0.0 && pdu_timeout_s <= cycle_s) {
            return Err(bad(
                "transport.options.pdu_timeout_s".into(),
                format!(
                    "must be within (0, cycle_time_s = {cycle_s}] s (a frame that misses its \
                     cycle is a lost cycle; bus_loss_cycles of them in a row are a bus loss), \
                     got {pdu_timeout_s} s"
                ),
            ));
        }
        if !(0x1600..=0x17ff).contains(&raw.rxpdo_index) {
            return Err(bad(
                "transport.options.rxpdo_index".into(),
                format!(
                    "0x{:04X} is not an RxPDO mapping object (0x1600..=0x17FF)",
                    raw.rxpdo_index
                ),
            ));
        }
        if !(0x1a00..=0x1bff).contains(&raw.txpdo_index) {
            return Err(bad(
                "transport.options.txpdo_index".into(),
                format!(
                    "0x{:04X} is not a TxPDO mapping object (0x1A00..=0x1BFF)",
                    raw.txpdo_index
                ),
            ));
        }
        for (key, list) in [("rxpdo", &raw.rxpdo), ("txpdo", &raw.txpdo)] {
            if list.len() > 16 {
                return Err(bad(
                    format!("transport.options.{key}"),
                    format!("{} entries, a mapping object holds at most 16", list.len()),
                ));
            }
        }
        let (ro, rlen) = offsets(&raw.rxpdo, &RX_OBJECTS, "rxpdo", &bad)?;
        let (to, tlen) = offsets(&raw.txpdo, &TX_OBJECTS, "txpdo", &bad)?;
        Ok(EthercatConfig {
            interface,
            expected_subdevices: expected,
            cycle_ns: cabinet.cycle_ns(),
            emulator: raw.emulator,
            distributed_clocks: raw.distributed_clocks,
            pdu_timeout_s,
            rxpdo_index: raw.rxpdo_index,
            txpdo_index: raw.txpdo_index,
            rxpdo: raw.rxpdo,
            txpdo: raw.txpdo,
            rx: RxOffsets {
                controlword: ro[0],
                mode_of_operation: ro[1],
                target_torque: ro[2],
                len: rlen,
            },
            tx: TxOffsets {
                statusword: to[0],
                mode_display: to[1],
                position_actual: to[2],
                velocity_actual: to[3],
                torque_actual: to[4],
                error_code: to[5],
                len: tlen,
            },
        })
    }
}

impl EthercatConfig {
    /// The cyclic frame's deadline, ns.
    pub fn pdu_timeout_ns(&self) -> u64 {
        arm_interfaces::clock::s_to_ns(self.pdu_timeout_s)
    }
}

impl RxOffsets {
    /// Writes `o` into one SubDevice's RxPDO image.
    pub fn encode(&self, o: &AxisOutputs, image: &mut [u8]) {
        image[self.controlword..self.controlword + 2].copy_from_slice(&o.controlword.to_le_bytes());
        image[self.mode_of_operation] = o.mode_of_operation as u8;
        image[self.target_torque..self.target_torque + 2]
            .copy_from_slice(&o.target_torque.to_le_bytes());
    }
}

impl TxOffsets {
    /// Reads one SubDevice's TxPDO image.
    pub fn decode(&self, image: &[u8]) -> AxisInputs {
        let u16_at = |o: usize| u16::from_le_bytes([image[o], image[o + 1]]);
        let i32_at =
            |o: usize| i32::from_le_bytes([image[o], image[o + 1], image[o + 2], image[o + 3]]);
        AxisInputs {
            statusword: u16_at(self.statusword),
            mode_display: image[self.mode_display] as i8,
            position_actual: i32_at(self.position_actual),
            velocity_actual: i32_at(self.velocity_actual),
            torque_actual: u16_at(self.torque_actual) as i16,
            error_code: u16_at(self.error_code),
        }
    }
}
