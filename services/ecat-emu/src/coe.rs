//! CoE (CANopen over EtherCAT) SDO service of an emulated SubDevice: decodes one mailbox
//! request written into SM0 and builds the response placed in SM1.
//!
//! Supported: expedited and normal (non-segmented) download, expedited upload (≤ 4 bytes) and
//! normal upload of up to `mailbox size − 16` bytes, abort transfers. Complete access, segmented
//! transfers and SDO information answer with an abort, as a device that lacks them would.
//!
//! Mailbox layout (ETG.1000.4 / .6): 6-byte mailbox header (length u16, address u16, channel and
//! priority u8, type in the low nibble and counter in bits 4–6 of the last byte), 2-byte CoE
//! header (service in bits 12–15), 4-byte SDO header (command specifier in bits 5–7, index u16,
//! sub-index u8), then up to 4 expedited data bytes or a u32 complete size and the data.

use crate::app::{AbortCode, Application};

/// Mailbox type: CoE.
const MAILBOX_TYPE_COE: u8 = 0x03;
/// CoE service: SDO request.
const COE_SDO_REQUEST: u8 = 0x02;
/// CoE service: SDO response.
const COE_SDO_RESPONSE: u8 = 0x03;

/// Handles one mailbox request; returns the response to place in the send mailbox (SM1), or
/// `None` when the request is not a CoE SDO request (it is then dropped, like an unsupported
/// mailbox protocol).
pub fn handle_request(
    app: &mut impl Application,
    request: &[u8],
    mailbox_size: usize,
) -> Option<Vec<u8>> {
    if request.len() < 12 {
        return None;
    }
    let counter = (request[5] >> 4) & 0x07;
    if request[5] & 0x0f != MAILBOX_TYPE_COE || request[7] >> 4 != COE_SDO_REQUEST {
        return None;
    }
    let length = u16::from_le_bytes([request[0], request[1]]) as usize;
    let cmd = request[8];
    let index = u16::from_le_bytes([request[9], request[10]]);
    let sub = request[11];
    let specifier = cmd >> 5;
    let complete_access = cmd & 0x10 != 0;
    if complete_access {
        return Some(abort(counter, index, sub, AbortCode::UNSUPPORTED_ACCESS));
    }
    match specifier {
        // Initiate download request.
        1 => {
            let expedited = cmd & 0x02 != 0;
            let result = if expedited {
                let n = if cmd & 0x01 != 0 {
                    4 - usize::from((cmd >> 2) & 0x03)
                } else {
                    4
                };
                app.sdo_write(index, sub, &request[12..12 + n.min(request.len() - 12)])
            } else {
                // Normal download: complete size then data, all in this mailbox.
                if request.len() < 16 {
                    Err(AbortCode::LENGTH_MISMATCH)
                } else {
                    let size =
                        u32::from_le_bytes([request[12], request[13], request[14], request[15]])
                            as usize;
                    if size + 10 > length || 16 + size > request.len() {
                        Err(AbortCode::LENGTH_MISMATCH)
                    } else {
                        app.sdo_write(index, sub, &request[16..16 + size])
                    }
                }
            };
            Some(match result {
                Ok(()) => response(counter, 0x60, index, sub, &[0; 4]),
                Err(code) => abort(counter, index, sub, code),
            })
        }
        // Initiate upload request.
        2 => Some(match app.sdo_read(index, sub) {
            Ok(data) if data.is_empty() => abort(counter, index, sub, AbortCode::GENERAL),
            Ok(data) if data.len() <= 4 => {
                let mut payload = [0u8; 4];
                payload[..data.len()].copy_from_slice(&data);
                let unused = (4 - data.len()) as u8;
                response(
                    counter,
                    0x40 | 0x02 | 0x01 | (unused << 2),
                    index,
                    sub,
                    &payload,
                )
            }
            Ok(data) if data.len() + 16 <= mailbox_size => {
                let mut payload = Vec::with_capacity(4 + data.len());
                payload.extend_from_slice(&(data.len() as u32).to_le_bytes());
                payload.extend_from_slice(&data);
                response(counter, 0x40 | 0x01, index, sub, &payload)
            }
            Ok(_) => abort(counter, index, sub, AbortCode::UNSUPPORTED_ACCESS),
            Err(code) => abort(counter, index, sub, code),
        }),
        // Abort from the MainDevice: nothing to answer.
        4 => None,
        _ => Some(abort(counter, index, sub, AbortCode::UNKNOWN_COMMAND)),
    }
}

fn response(counter: u8, cmd: u8, index: u16, sub: u8, payload: &[u8]) -> Vec<u8> {
    let length = (2 + 4 + payload.len()) as u16;
    let mut out = Vec::with_capacity(12 + payload.len());
    out.extend_from_slice(&length.to_le_bytes());
    out.extend_from_slice(&[0, 0, 0, MAILBOX_TYPE_COE | (counter << 4)]);
    out.extend_from_slice(&[0x00, COE_SDO_RESPONSE << 4]);
    out.push(cmd);
    out.extend_from_slice(&index.to_le_bytes());
    out.push(sub);
    out.extend_from_slice(payload);
    out
}

fn abort(counter: u8, index: u16, sub: u8, code: AbortCode) -> Vec<u8> {
    response(counter, 0x80, index, sub, &code.0.to_le_bytes())
}
