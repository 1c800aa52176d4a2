//! PDO mapping and assignment objects (0x1600–0x1603, 0x1A00–0x1A03, 0x1C12, 0x1C13) for an
//! [`Application`](crate::Application), and the packing of the process-data images they
//! describe.
//!
//! The CiA 301 rules are enforced: a mapping or assignment is changed only in PRE-OP, by writing
//! sub-index 0 to zero, the entries, then sub-index 0 to the entry count; every mapped entry must
//! be in the device's catalogue of mappable objects for that direction (or a padding entry with
//! index 0), and a whole number of bytes.
//!
//! # Examples
//!
//! ```
//! use arm_ecat_emu::pdo::{MappableObject, PdoDirection, PdoMap};
//! let catalogue = vec![
//!     MappableObject { index: 0x6040, sub: 0, bits: 16, direction: PdoDirection::Rx },
//!     MappableObject { index: 0x6041, sub: 0, bits: 16, direction: PdoDirection::Tx },
//! ];
//! let mut map = PdoMap::new(catalogue, &[(0x6040, 0)], &[(0x6041, 0)]);
//! assert_eq!(map.sizes(), (2, 2));
//! map.set_editable(true);
//! map.sdo_write(0x1600, 0, &[0]).unwrap();
//! assert_eq!(map.sizes(), (0, 2));
//! ```

use crate::app::AbortCode;

/// Direction of a PDO, seen from the SubDevice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PdoDirection {
    /// RxPDO: outputs, MainDevice → SubDevice (SM2, mapping objects 0x1600+).
    Rx,
    /// TxPDO: inputs, SubDevice → MainDevice (SM3, mapping objects 0x1A00+).
    Tx,
}

/// An object that may be mapped into a PDO.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MappableObject {
    /// Object index.
    pub index: u16,
    /// Sub-index.
    pub sub: u8,
    /// Size in bits (a multiple of 8).
    pub bits: u8,
    /// The direction it may be mapped in.
    pub direction: PdoDirection,
}

/// First RxPDO mapping object.
pub const RX_MAPPING_BASE: u16 = 0x1600;
/// First TxPDO mapping object.
pub const TX_MAPPING_BASE: u16 = 0x1a00;
/// SM2 (outputs) PDO assignment.
pub const RX_ASSIGN: u16 = 0x1c12;
/// SM3 (inputs) PDO assignment.
pub const TX_ASSIGN: u16 = 0x1c13;
/// Mapping objects per direction.
pub const PDOS_PER_DIRECTION: usize = 4;
/// Entries per mapping object.
pub const ENTRIES_PER_PDO: usize = 16;
/// Largest process-data image per direction, bytes (the SM buffer size of the emulated ESC).
pub const MAX_IMAGE_BYTES: usize = 256;

#[derive(Debug, Clone, Copy, Default)]
struct Pdo {
    entries: [u32; ENTRIES_PER_PDO],
    count: u8,
}

#[derive(Debug, Clone, Copy, Default)]
struct Assign {
    pdos: [u16; PDOS_PER_DIRECTION],
    count: u8,
}

/// One mapped entry of an image: object, byte offset and length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MappedEntry {
    /// Object index (0 for padding).
    pub index: u16,
    /// Sub-index.
    pub sub: u8,
    /// Byte offset in the image.
    pub offset: usize,
    /// Length in bytes.
    pub len: usize,
}

/// The PDO mapping and assignment objects of one device and the image layout they imply.
#[derive(Debug, Clone)]
pub struct PdoMap {
    catalogue: Vec<MappableObject>,
    rx: [Pdo; PDOS_PER_DIRECTION],
    tx: [Pdo; PDOS_PER_DIRECTION],
    rx_assign: Assign,
    tx_assign: Assign,
    editable: bool,
    rx_layout: Vec<MappedEntry>,
    tx_layout: Vec<MappedEntry>,
}

fn entry_word(index: u16, sub: u8, bits: u8) -> u32 {
    (u32::from(index) << 16) | (u32::from(sub) << 8) | u32::from(bits)
}

impl PdoMap {
    /// A map with `catalogue` as the mappable objects and a default mapping: `default_rx` in
    /// 0x1600 assigned to SM2, `default_tx` in 0x1A00 assigned to SM3 (each `(index, sub)` must
    /// be in the catalogue).
    pub fn new(
        catalogue: Vec<MappableObject>,
        default_rx: &[(u16, u8)],
        default_tx: &[(u16, u8)],
    ) -> Self {
        let mut map = Self {
            catalogue,
            rx: [Pdo::default(); PDOS_PER_DIRECTION],
            tx: [Pdo::default(); PDOS_PER_DIRECTION],
            rx_assign: Assign::default(),
            tx_assign: Assign::default(),
            editable: false,
            rx_layout: Vec::new(),
            tx_layout: Vec::new(),
        };
        for (dir, list) in [
            (PdoDirection::Rx, default_rx),
            (PdoDirection::Tx, default_tx),
        ] {
            let mut pdo = Pdo::default();
            for &(index, sub) in list.iter().take(ENTRIES_PER_PDO) {
                let bits = map.find(index, sub, dir).map_or(0, |o| o.bits);
                pdo.entries[pdo.count as usize] = entry_word(index, sub, bits);
                pdo.count += 1;
            }
            let (base, assign) = match dir {
                PdoDirection::Rx => {
                    map.rx[0] = pdo;
                    (RX_MAPPING_BASE, &mut map.rx_assign)
                }
                PdoDirection::Tx => {
                    map.tx[0] = pdo;
                    (TX_MAPPING_BASE, &mut map.tx_assign)
                }
            };
            if !list.is_empty() {
                assign.pdos[0] = base;
                assign.count = 1;
            }
        }
        map.relayout();
        map
    }

    fn find(&self, index: u16, sub: u8, dir: PdoDirection) -> Option<MappableObject> {
        self.catalogue
            .iter()
            .copied()
            .find(|o| o.index == index && o.sub == sub && o.direction == dir)
    }

    /// Allows (PRE-OP) or forbids (all other states) changes; call it from
    /// [`Application::al_state_changed`](crate::Application::al_state_changed).
    pub fn set_editable(&mut self, editable: bool) {
        self.editable = editable;
    }

    /// Whether `index` is one of the objects this map answers.
    pub fn handles(index: u16) -> bool {
        let rx = RX_MAPPING_BASE..RX_MAPPING_BASE + PDOS_PER_DIRECTION as u16;
        let tx = TX_MAPPING_BASE..TX_MAPPING_BASE + PDOS_PER_DIRECTION as u16;
        rx.contains(&index) || tx.contains(&index) || index == RX_ASSIGN || index == TX_ASSIGN
    }

    /// Image sizes in bytes `(outputs, inputs)` of the current assignment.
    pub fn sizes(&self) -> (usize, usize) {
        let size = |l: &[MappedEntry]| l.last().map_or(0, |e| e.offset + e.len);
        (size(&self.rx_layout), size(&self.tx_layout))
    }

    /// The outputs (RxPDO) layout.
    pub fn rx_layout(&self) -> &[MappedEntry] {
        &self.rx_layout
    }

    /// The inputs (TxPDO) layout.
    pub fn tx_layout(&self) -> &[MappedEntry] {
        &self.tx_layout
    }

    /// Calls `f(index, sub, bytes)` for every mapped output object in `rx` (padding skipped).
    pub fn unpack_outputs(&self, rx: &[u8], mut f: impl FnMut(u16, u8, &[u8])) {
        for e in &self.rx_layout {
            if e.index != 0 && e.offset + e.len <= rx.len() {
                f(e.index, e.sub, &rx[e.offset..e.offset + e.len]);
            }
        }
    }

    /// Calls `f(index, sub, bytes)` to fill every mapped input object of `tx`.
    pub fn pack_inputs(&self, tx: &mut [u8], mut f: impl FnMut(u16, u8, &mut [u8])) {
        for e in &self.tx_layout {
            if e.index != 0 && e.offset + e.len <= tx.len() {
                f(e.index, e.sub, &mut tx[e.offset..e.offset + e.len]);
            }
        }
    }

    fn relayout(&mut self) {
        self.rx_layout = Self::layout(&self.rx, &self.rx_assign, RX_MAPPING_BASE);
        self.tx_layout = Self::layout(&self.tx, &self.tx_assign, TX_MAPPING_BASE);
    }

    fn layout(pdos: &[Pdo; PDOS_PER_DIRECTION], assign: &Assign, base: u16) -> Vec<MappedEntry> {
        let mut out = Vec::new();
        let mut offset = 0;
        for &p in &assign.pdos[..assign.count as usize] {
            let pdo = &pdos[(p - base) as usize];
            for &w in &pdo.entries[..pdo.count as usize] {
                let len = ((w & 0xff) / 8) as usize;
                out.push(MappedEntry {
                    index: (w >> 16) as u16,
                    sub: (w >> 8) as u8,
                    offset,
                    len,
                });
                offset += len;
            }
        }
        out
    }

    fn pdo_bytes(pdo: &Pdo) -> usize {
        pdo.entries[..pdo.count as usize]
            .iter()
            .map(|w| ((w & 0xff) / 8) as usize)
            .sum()
    }

    /// Answers an SDO upload of one of the objects of [`PdoMap::handles`].
    pub fn sdo_read(&self, index: u16, sub: u8) -> Result<Vec<u8>, AbortCode> {
        let (pdo, assign) = self.locate(index)?;
        if let Some(pdo) = pdo {
            return match sub {
                0 => Ok(vec![pdo.count]),
                s if usize::from(s) <= ENTRIES_PER_PDO => {
                    Ok(pdo.entries[usize::from(s) - 1].to_le_bytes().to_vec())
                }
                _ => Err(AbortCode::SUB_INDEX_DOES_NOT_EXIST),
            };
        }
        let assign = assign.expect("either a PDO or an assignment");
        match sub {
            0 => Ok(vec![assign.count]),
            s if usize::from(s) <= PDOS_PER_DIRECTION => {
                Ok(assign.pdos[usize::from(s) - 1].to_le_bytes().to_vec())
            }
            _ => Err(AbortCode::SUB_INDEX_DOES_NOT_EXIST),
        }
    }

    fn locate(&self, index: u16) -> Result<(Option<&Pdo>, Option<&Assign>), AbortCode> {
        let n = PDOS_PER_DIRECTION as u16;
        if (RX_MAPPING_BASE..RX_MAPPING_BASE + n).contains(&index) {
            Ok((Some(&self.rx[(index - RX_MAPPING_BASE) as usize]), None))
        } else if (TX_MAPPING_BASE..TX_MAPPING_BASE + n).contains(&index) {
            Ok((Some(&self.tx[(index - TX_MAPPING_BASE) as usize]), None))
        } else if index == RX_ASSIGN {
            Ok((None, Some(&self.rx_assign)))
        } else if index == TX_ASSIGN {
            Ok((None, Some(&self.tx_assign)))
        } else {
            Err(AbortCode::OBJECT_DOES_NOT_EXIST)
        }
    }

    /// Answers an SDO download of one of the objects of [`PdoMap::handles`].
    pub fn sdo_write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), AbortCode> {
        self.locate(index)?;
        if !self.editable {
            return Err(AbortCode::DEVICE_STATE);
        }
        let n = PDOS_PER_DIRECTION as u16;
        let mapping = if (RX_MAPPING_BASE..RX_MAPPING_BASE + n).contains(&index) {
            Some((PdoDirection::Rx, (index - RX_MAPPING_BASE) as usize))
        } else if (TX_MAPPING_BASE..TX_MAPPING_BASE + n).contains(&index) {
            Some((PdoDirection::Tx, (index - TX_MAPPING_BASE) as usize))
        } else {
            None
        };
        if let Some((dir, slot)) = mapping {
            self.write_mapping(dir, slot, sub, data)?;
        } else {
            let dir = if index == RX_ASSIGN {
                PdoDirection::Rx
            } else {
                PdoDirection::Tx
            };
            self.write_assign(dir, sub, data)?;
        }
        self.relayout();
        Ok(())
    }

    fn write_mapping(
        &mut self,
        dir: PdoDirection,
        slot: usize,
        sub: u8,
        data: &[u8],
    ) -> Result<(), AbortCode> {
        let mut pdo = match dir {
            PdoDirection::Rx => self.rx[slot],
            PdoDirection::Tx => self.tx[slot],
        };
        if sub == 0 {
            let [count] = data else {
                return Err(AbortCode::LENGTH_MISMATCH);
            };
            if usize::from(*count) > ENTRIES_PER_PDO {
                return Err(AbortCode::VALUE_RANGE);
            }
            for &w in &pdo.entries[..usize::from(*count)] {
                let (index, s, bits) = ((w >> 16) as u16, (w >> 8) as u8, w as u8);
                if bits == 0 || bits % 8 != 0 {
                    return Err(AbortCode::NOT_MAPPABLE);
                }
                if index != 0 && self.find(index, s, dir).is_none_or(|o| o.bits != bits) {
                    return Err(AbortCode::NOT_MAPPABLE);
                }
            }
            pdo.count = *count;
            if Self::pdo_bytes(&pdo) > MAX_IMAGE_BYTES {
                return Err(AbortCode::PDO_TOO_LONG);
            }
        } else {
            if usize::from(sub) > ENTRIES_PER_PDO {
                return Err(AbortCode::SUB_INDEX_DOES_NOT_EXIST);
            }
            if pdo.count != 0 {
                return Err(AbortCode::UNSUPPORTED_ACCESS);
            }
            let Ok(bytes) = <[u8; 4]>::try_from(data) else {
                return Err(AbortCode::LENGTH_MISMATCH);
            };
            pdo.entries[usize::from(sub) - 1] = u32::from_le_bytes(bytes);
        }
        match dir {
            PdoDirection::Rx => self.rx[slot] = pdo,
            PdoDirection::Tx => self.tx[slot] = pdo,
        }
        Ok(())
    }

    fn write_assign(&mut self, dir: PdoDirection, sub: u8, data: &[u8]) -> Result<(), AbortCode> {
        let (mut assign, base) = match dir {
            PdoDirection::Rx => (self.rx_assign, RX_MAPPING_BASE),
            PdoDirection::Tx => (self.tx_assign, TX_MAPPING_BASE),
        };
        if sub == 0 {
            let [count] = data else {
                return Err(AbortCode::LENGTH_MISMATCH);
            };
            if usize::from(*count) > PDOS_PER_DIRECTION {
                return Err(AbortCode::VALUE_RANGE);
            }
            for &p in &assign.pdos[..usize::from(*count)] {
                if !(base..base + PDOS_PER_DIRECTION as u16).contains(&p) {
                    return Err(AbortCode::VALUE_RANGE);
                }
            }
            assign.count = *count;
            let pdos = match dir {
                PdoDirection::Rx => &self.rx,
                PdoDirection::Tx => &self.tx,
            };
            let total: usize = assign.pdos[..assign.count as usize]
                .iter()
                .map(|&p| Self::pdo_bytes(&pdos[(p - base) as usize]))
                .sum();
            if total > MAX_IMAGE_BYTES {
                return Err(AbortCode::PDO_TOO_LONG);
            }
        } else {
            if usize::from(sub) > PDOS_PER_DIRECTION {
                return Err(AbortCode::SUB_INDEX_DOES_NOT_EXIST);
            }
            if assign.count != 0 {
                return Err(AbortCode::UNSUPPORTED_ACCESS);
            }
            let Ok(bytes) = <[u8; 2]>::try_from(data) else {
                return Err(AbortCode::LENGTH_MISMATCH);
            };
            assign.pdos[usize::from(sub) - 1] = u16::from_le_bytes(bytes);
        }
        match dir {
            PdoDirection::Rx => self.rx_assign = assign,
            PdoDirection::Tx => self.tx_assign = assign,
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sut() -> PdoMap {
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
        ];
        PdoMap::new(catalogue, &[(0x7000, 1)], &[(0x6000, 1)])
    }

    #[test]
    fn mapping_changes_are_refused_outside_pre_op() {
        let mut sut = sut();
        assert_eq!(sut.sdo_write(0x1600, 0, &[0]), Err(AbortCode::DEVICE_STATE));
    }

    #[test]
    fn remapping_by_the_cia301_sequence_changes_the_image_layout() {
        let mut sut = sut();
        sut.set_editable(true);
        sut.sdo_write(0x1600, 0, &[0]).unwrap();
        sut.sdo_write(0x1600, 1, &0x7000_0220u32.to_le_bytes())
            .unwrap();
        sut.sdo_write(0x1600, 2, &0x7000_0110u32.to_le_bytes())
            .unwrap();
        sut.sdo_write(0x1600, 0, &[2]).unwrap();
        assert_eq!(sut.sizes(), (6, 2));
        assert_eq!(
            sut.rx_layout()[1],
            MappedEntry {
                index: 0x7000,
                sub: 1,
                offset: 4,
                len: 2
            }
        );
    }

    #[test]
    fn an_entry_in_the_wrong_direction_is_not_mappable() {
        let mut sut = sut();
        sut.set_editable(true);
        sut.sdo_write(0x1600, 0, &[0]).unwrap();
        sut.sdo_write(0x1600, 1, &0x6000_0110u32.to_le_bytes())
            .unwrap();
        assert_eq!(sut.sdo_write(0x1600, 0, &[1]), Err(AbortCode::NOT_MAPPABLE));
    }

    #[test]
    fn entries_are_written_only_while_sub_index_zero_is_zero() {
        let mut sut = sut();
        sut.set_editable(true);
        assert_eq!(
            sut.sdo_write(0x1600, 1, &0x7000_0110u32.to_le_bytes()),
            Err(AbortCode::UNSUPPORTED_ACCESS)
        );
    }
}
