//! `SimpleAxis`: the test application shipped with the emulator, a velocity-commanded axis
//! integrating its position (not a mirror: the inputs are the integrated state).
//!
//! | object | name | PDO | type, unit |
//! |---|---|---|---|
//! | 0x1000 | device type | | u32 |
//! | 0x1008 | device name | | string |
//! | 0x1018:01–04 | identity (vendor, product, revision, serial) | | u32 |
//! | 0x7000:01 | control (bit 0 = enable) | Rx | u16 |
//! | 0x7000:02 | velocity set-point | Rx | i32, counts/s |
//! | 0x6000:01 | status (bit 0 = enabled, bit 1 = limited, bit 15 = watchdog tripped) | Tx | u16 |
//! | 0x6000:02 | position | Tx | i32, counts |
//! | 0x6000:03 | outputs received in OP | Tx | u32 |
//! | 0x8000:01 | velocity limit | | u32, counts/s (read-write) |
//!
//! Default mapping: 0x1600 = {0x7000:01, 0x7000:02}, 0x1A00 = {0x6000:01, 0x6000:02,
//! 0x6000:03}, assigned in 0x1C12/0x1C13. Leaving OP disables the axis (safe state).

use crate::app::{AbortCode, AlState, Application};
use crate::pdo::{MappableObject, PdoDirection, PdoMap};
use std::time::Duration;

/// Device name in 0x1008.
pub const SIMPLE_AXIS_NAME: &str = "SimpleAxis";

/// The shipped test application (see the module docs for its object dictionary).
#[derive(Debug, Clone)]
pub struct SimpleAxis {
    serial: u32,
    pdo: PdoMap,
    control: u16,
    velocity_set: i32,
    velocity_limit: u32,
    position: f64,
    limited: bool,
    watchdog_tripped: bool,
    outputs_received: u32,
}

impl SimpleAxis {
    /// A disabled axis at position 0 with serial number `serial` and a limit of 100 000
    /// counts/s.
    pub fn new(serial: u32) -> Self {
        let catalogue = vec![
            MappableObject {
                index: 0x7000,
                sub: 1,
                bits: 16,
                direction: PdoDirection::Rx,
            },
            MappableObject {
                index: 0x7000,
                sub: 2,
                bits: 32,
                direction: PdoDirection::Rx,
            },
            MappableObject {
                index: 0x6000,
                sub: 1,
                bits: 16,
                direction: PdoDirection::Tx,
            },
            MappableObject {
                index: 0x6000,
                sub: 2,
                bits: 32,
                direction: PdoDirection::Tx,
            },
            MappableObject {
                index: 0x6000,
                sub: 3,
                bits: 32,
                direction: PdoDirection::Tx,
            },
        ];
        Self {
            serial,
            pdo: PdoMap::new(
                catalogue,
                &[(0x7000, 1), (0x7000, 2)],
                &[(0x6000, 1), (0x6000, 2), (0x6000, 3)],
            ),
            control: 0,
            velocity_set: 0,
            velocity_limit: 100_000,
            position: 0.0,
            limited: false,
            watchdog_tripped: false,
            outputs_received: 0,
        }
    }

    /// Position, counts.
    pub fn position(&self) -> f64 {
        self.position
    }

    /// Whether the axis is enabled (control bit 0 received in OP).
    pub fn enabled(&self) -> bool {
        self.control & 1 != 0
    }

    /// Whether the process-data watchdog has taken the device out of OP.
    pub fn watchdog_tripped(&self) -> bool {
        self.watchdog_tripped
    }

    /// The PDO map (for tests).
    pub fn pdo_map(&self) -> &PdoMap {
        &self.pdo
    }
}

impl Application for SimpleAxis {
    fn sdo_read(&mut self, index: u16, sub: u8) -> Result<Vec<u8>, AbortCode> {
        if PdoMap::handles(index) {
            return self.pdo.sdo_read(index, sub);
        }
        match (index, sub) {
            (0x1000, 0) => Ok(0u32.to_le_bytes().to_vec()),
            (0x1008, 0) => Ok(SIMPLE_AXIS_NAME.as_bytes().to_vec()),
            (0x1018, 0) => Ok(vec![4]),
            (0x1018, 1) => Ok(0x0000_0e5au32.to_le_bytes().to_vec()),
            (0x1018, 2) => Ok(1u32.to_le_bytes().to_vec()),
            (0x1018, 3) => Ok(1u32.to_le_bytes().to_vec()),
            (0x1018, 4) => Ok(self.serial.to_le_bytes().to_vec()),
            (0x7000, 1) => Ok(self.control.to_le_bytes().to_vec()),
            (0x7000, 2) => Ok(self.velocity_set.to_le_bytes().to_vec()),
            (0x6000, 2) => Ok((self.position as i32).to_le_bytes().to_vec()),
            (0x8000, 0) => Ok(vec![1]),
            (0x8000, 1) => Ok(self.velocity_limit.to_le_bytes().to_vec()),
            (0x1000 | 0x1008 | 0x1018 | 0x6000 | 0x7000 | 0x8000, _) => {
                Err(AbortCode::SUB_INDEX_DOES_NOT_EXIST)
            }
            _ => Err(AbortCode::OBJECT_DOES_NOT_EXIST),
        }
    }

    fn sdo_write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), AbortCode> {
        if PdoMap::handles(index) {
            return self.pdo.sdo_write(index, sub, data);
        }
        match (index, sub) {
            (0x8000, 1) => {
                let v = <[u8; 4]>::try_from(data).map_err(|_| AbortCode::LENGTH_MISMATCH)?;
                self.velocity_limit = u32::from_le_bytes(v);
                Ok(())
            }
            (0x1000 | 0x1008 | 0x1018 | 0x6000, _) => Err(AbortCode::READ_ONLY),
            (0x8000, _) => Err(AbortCode::SUB_INDEX_DOES_NOT_EXIST),
            _ => Err(AbortCode::OBJECT_DOES_NOT_EXIST),
        }
    }

    fn process_outputs(&mut self, rx: &[u8]) {
        self.outputs_received = self.outputs_received.wrapping_add(1);
        let (control, velocity) = (&mut self.control, &mut self.velocity_set);
        self.pdo
            .unpack_outputs(rx, |index, sub, b| match (index, sub) {
                (0x7000, 1) => *control = u16::from_le_bytes([b[0], b[1]]),
                (0x7000, 2) => *velocity = i32::from_le_bytes([b[0], b[1], b[2], b[3]]),
                _ => {}
            });
    }

    fn process_inputs(&mut self, tx: &mut [u8]) {
        let status = u16::from(self.enabled())
            | (u16::from(self.limited) << 1)
            | (u16::from(self.watchdog_tripped) << 15);
        let position = self.position.round() as i32;
        let received = self.outputs_received;
        self.pdo
            .pack_inputs(tx, |index, sub, b| match (index, sub) {
                (0x6000, 1) => b.copy_from_slice(&status.to_le_bytes()),
                (0x6000, 2) => b.copy_from_slice(&position.to_le_bytes()),
                (0x6000, 3) => b.copy_from_slice(&received.to_le_bytes()),
                _ => {}
            });
    }

    fn tick(&mut self, dt: Duration) {
        if !self.enabled() {
            return;
        }
        let limit = self.velocity_limit.min(i32::MAX as u32) as i32;
        let v = self.velocity_set.clamp(-limit, limit);
        self.limited = v != self.velocity_set;
        self.position += f64::from(v) * dt.as_secs_f64();
    }

    fn process_data_sizes(&self) -> Option<(usize, usize)> {
        Some(self.pdo.sizes())
    }

    fn al_state_changed(&mut self, state: AlState, error: bool) {
        self.pdo.set_editable(state == AlState::PreOp);
        if state != AlState::Op {
            self.control = 0;
            self.velocity_set = 0;
        }
        if error && state == AlState::SafeOp {
            self.watchdog_tripped = true;
        }
    }
}
