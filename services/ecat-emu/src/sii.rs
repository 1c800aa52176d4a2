//! The SII EEPROM image of an emulated SubDevice, generated from an [`EscConfig`].
//!
//! Layout (word addresses, ETG.1000.6 / ETG.2010): 0x0000–0x0007 ESC configuration area with
//! the station alias (word 4) and its CRC-8 (word 7); identity at 0x0008 (vendor, product,
//! revision, serial, each u32); the standard mailbox offsets and sizes at 0x0018 and the
//! supported mailbox protocols at 0x001C; the EEPROM size at 0x003E; then, from word 0x0040,
//! categories (type u16, length in words u16, data): strings, general (with the CoE details),
//! FMMU usage, sync managers, and the end marker 0xFFFF.
//!
//! # Examples
//!
//! ```
//! use arm_ecat_emu::{sii, EscConfig};
//! let image = sii::generate(&EscConfig::default());
//! assert_eq!(u32::from_le_bytes(image[16..20].try_into().unwrap()), EscConfig::default().vendor_id);
//! ```

use crate::EscConfig;

/// Category type: strings.
const CAT_STRINGS: u16 = 10;
/// Category type: general.
const CAT_GENERAL: u16 = 30;
/// Category type: FMMU usage.
const CAT_FMMU: u16 = 40;
/// Category type: sync managers.
const CAT_SYNC_MANAGER: u16 = 41;
/// Category type: end marker.
const CAT_END: u16 = 0xffff;

/// Size of the generated image in bytes (the EEPROM size word at 0x003E says 2 KiB).
pub const IMAGE_BYTES: usize = 2048;

/// CRC-8 of the ESC configuration area (polynomial 0x07, initial value 0xFF), as the ESC checks
/// it on EEPROM load.
pub fn config_area_crc(bytes: &[u8]) -> u8 {
    let mut crc: u8 = 0xff;
    for &b in bytes {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ 0x07
            } else {
                crc << 1
            };
        }
    }
    crc
}

fn push_category(out: &mut Vec<u8>, kind: u16, mut data: Vec<u8>) {
    if data.len() % 2 != 0 {
        data.push(0);
    }
    out.extend_from_slice(&kind.to_le_bytes());
    out.extend_from_slice(&((data.len() / 2) as u16).to_le_bytes());
    out.extend_from_slice(&data);
}

fn sm_entry(start: u16, len: u16, control: u8, kind: u8) -> [u8; 8] {
    let s = start.to_le_bytes();
    let l = len.to_le_bytes();
    [s[0], s[1], l[0], l[1], control, 0x00, 0x01, kind]
}

/// Sync-manager control byte: mailbox mode, MainDevice writes, PDI (DLS-user) event.
pub const SM_CONTROL_MAILBOX_WRITE: u8 = 0x26;
/// Sync-manager control byte: mailbox mode, MainDevice reads, PDI (DLS-user) event.
pub const SM_CONTROL_MAILBOX_READ: u8 = 0x22;
/// Sync-manager control byte: buffered mode, MainDevice writes, PDI event, watchdog enabled.
pub const SM_CONTROL_OUTPUTS: u8 = 0x64;
/// Sync-manager control byte: buffered mode, MainDevice reads, PDI event.
pub const SM_CONTROL_INPUTS: u8 = 0x20;

/// Generates the EEPROM image for `config`.
pub fn generate(config: &EscConfig) -> Vec<u8> {
    let mut img = vec![0u8; 0x80];
    // ESC configuration area: PDI control (SPI-less "none"), alias, CRC.
    img[8..10].copy_from_slice(&config.station_alias.to_le_bytes());
    let crc = config_area_crc(&img[0..14]);
    img[14] = crc;
    img[16..20].copy_from_slice(&config.vendor_id.to_le_bytes());
    img[20..24].copy_from_slice(&config.product_code.to_le_bytes());
    img[24..28].copy_from_slice(&config.revision.to_le_bytes());
    img[28..32].copy_from_slice(&config.serial.to_le_bytes());
    // Standard mailbox: receive (MainDevice -> SubDevice, SM0) and send (SM1).
    img[0x30..0x32].copy_from_slice(&config.mailbox_out_start.to_le_bytes());
    img[0x32..0x34].copy_from_slice(&config.mailbox_size.to_le_bytes());
    img[0x34..0x36].copy_from_slice(&config.mailbox_in_start.to_le_bytes());
    img[0x36..0x38].copy_from_slice(&config.mailbox_size.to_le_bytes());
    // Supported mailbox protocols: CoE.
    img[0x38..0x3a].copy_from_slice(&0x0004u16.to_le_bytes());
    // EEPROM size: (value + 1) KiBit; 15 -> 2 KiB.
    img[0x7c..0x7e].copy_from_slice(&15u16.to_le_bytes());
    img[0x7e..0x80].copy_from_slice(&1u16.to_le_bytes());

    // Strings: 1 = order code/name shown by ethercrab, 2 = long description.
    let mut strings = vec![2u8];
    for s in [&config.name, &config.description] {
        let bytes = s.as_bytes();
        let n = bytes.len().min(255);
        strings.push(n as u8);
        strings.extend_from_slice(&bytes[..n]);
    }
    push_category(&mut img, CAT_STRINGS, strings);

    // General: group 0, image 0, order string 1, name string 2, CoE details = SDO, PDO assign,
    // PDO configuration; no FoE/EoE; flags 0; ports 0 and 1 EBUS; no physical memory address.
    let mut general = vec![0u8; 32];
    general[2] = 1;
    general[3] = 2;
    general[5] = 0x01 | 0x04 | 0x08;
    general[14] = 0x33;
    push_category(&mut img, CAT_GENERAL, general);

    // FMMU usage: 0 outputs, 1 inputs, 2 mailbox state, 3 unused.
    push_category(&mut img, CAT_FMMU, vec![0x01, 0x02, 0x03, 0xff]);

    let mut sms = Vec::with_capacity(32);
    sms.extend_from_slice(&sm_entry(
        config.mailbox_out_start,
        config.mailbox_size,
        SM_CONTROL_MAILBOX_WRITE,
        1,
    ));
    sms.extend_from_slice(&sm_entry(
        config.mailbox_in_start,
        config.mailbox_size,
        SM_CONTROL_MAILBOX_READ,
        2,
    ));
    sms.extend_from_slice(&sm_entry(config.outputs_start, 0, SM_CONTROL_OUTPUTS, 3));
    sms.extend_from_slice(&sm_entry(config.inputs_start, 0, SM_CONTROL_INPUTS, 4));
    push_category(&mut img, CAT_SYNC_MANAGER, sms);

    img.extend_from_slice(&CAT_END.to_le_bytes());
    img.extend_from_slice(&0u16.to_le_bytes());
    img.resize(IMAGE_BYTES, 0xff);
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_of_the_configuration_area_matches_the_esc_algorithm_check_value() {
        // CRC-8, polynomial 0x07, initial 0xFF, not reflected, no final XOR, over "123456789".
        assert_eq!(config_area_crc(b"123456789"), 0xfb);
    }

    #[test]
    fn generated_image_ends_its_category_list_with_the_end_marker() {
        let img = generate(&EscConfig::default());
        let mut word = 0x40usize;
        let mut kinds = Vec::new();
        loop {
            let kind = u16::from_le_bytes([img[word * 2], img[word * 2 + 1]]);
            let len = u16::from_le_bytes([img[word * 2 + 2], img[word * 2 + 3]]) as usize;
            kinds.push(kind);
            if kind == CAT_END {
                break;
            }
            word += 2 + len;
        }
        assert_eq!(
            kinds,
            vec![
                CAT_STRINGS,
                CAT_GENERAL,
                CAT_FMMU,
                CAT_SYNC_MANAGER,
                CAT_END
            ]
        );
    }
}
