//! [`LaunchKey`]: the secret of one launch, and the message authentication codes made with it.
//!
//! iceoryx2 lets any process of the same user open a service, and its `max_publishers` limit is
//! first come, first served. So the loop closer (plant or bridge) does not trust who sent a
//! command: the supervisor makes a fresh 128-bit key per launch, hands it to the processes it
//! starts through their stdin pipe (never a command line, never the environment — both are
//! readable by every process of the user in `/proc`), and every [`JointCommand`] and
//! [`OperatorRequest`] carries a 64-bit SipHash-2-4 tag of its fields under that key. A message
//! without the right tag is foreign: rejected and counted, and a stream of them latches a fault.
//!
//! The tag covers every field the receiver acts on, so a copied sample cannot be replayed with
//! another `seq` or torque; a replay of the same sample is caught by the gate's `seq` check.
//! Each message kind hashes its own tag byte first, so a tag is never valid for another kind.
//! Cost: ~0.1 µs to sign and ~0.1 µs to verify a 6-joint command (`cargo run --release -p
//! arm-interfaces --example auth_cost`, beside 0.02 µs to build it), against a loop of 10–30 µs.
//!
//! A process started without a key (by hand, by a test, by `arm bench`) signs nothing and
//! checks nothing; the launch always starts its processes with one.

use crate::{JointCommand, OperatorRequest, TuningRequest};
use siphasher::sip::SipHasher24;
use std::hash::Hasher;
use std::io::Read;

/// Environment variable that tells a process to read its [`LaunchKey`] from stdin. Its value is
/// always [`KEY_FROM_STDIN`], never the key.
pub const KEY_ENV: &str = "RBF_ARM_LAUNCH_KEY";
/// The only value of [`KEY_ENV`]: the key is the first line of stdin, as 32 hex digits.
pub const KEY_FROM_STDIN: &str = "stdin";

/// Domain-separation tags, one per signed message kind.
const TAG_COMMAND: u8 = 1;
const TAG_OPERATOR: u8 = 2;
const TAG_TUNING: u8 = 3;

/// The secret of one launch: 128 bits from the OS's random source.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct LaunchKey([u8; 16]);

impl std::fmt::Debug for LaunchKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never printed: a log line must not leak it.
        f.write_str("LaunchKey(..)")
    }
}

/// Why no key could be made or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LaunchKeyError {
    /// The OS's random source could not be read.
    #[error("cannot read /dev/urandom for the launch key: {0}")]
    Random(#[source] std::io::Error),
    /// stdin could not be read.
    #[error("{KEY_ENV}={KEY_FROM_STDIN} but stdin could not be read: {0}")]
    Stdin(#[source] std::io::Error),
    /// The text is not 32 hex digits.
    #[error("the launch key on stdin is not 32 hex digits")]
    Malformed,
    /// The environment variable has another value.
    #[error("{KEY_ENV} must be '{KEY_FROM_STDIN}' (the key itself never goes in the environment)")]
    BadEnv,
}

impl LaunchKey {
    /// A fresh key from `/dev/urandom`.
    pub fn generate() -> Result<Self, LaunchKeyError> {
        let mut k = [0u8; 16];
        std::fs::File::open("/dev/urandom")
            .and_then(|mut f| f.read_exact(&mut k))
            .map_err(LaunchKeyError::Random)?;
        Ok(LaunchKey(k))
    }

    /// A key from its bytes (tests).
    pub const fn from_bytes(bytes: [u8; 16]) -> Self {
        LaunchKey(bytes)
    }

    /// The 32 lower-case hex digits the supervisor writes to a child's stdin.
    pub fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Parses 32 hex digits (surrounding whitespace ignored).
    pub fn from_hex(text: &str) -> Result<Self, LaunchKeyError> {
        let t = text.trim();
        if t.len() != 32 || !t.is_ascii() {
            return Err(LaunchKeyError::Malformed);
        }
        let mut k = [0u8; 16];
        for (i, b) in k.iter_mut().enumerate() {
            *b = u8::from_str_radix(&t[2 * i..2 * i + 2], 16)
                .map_err(|_| LaunchKeyError::Malformed)?;
        }
        Ok(LaunchKey(k))
    }

    /// The key this process was started with: read from stdin when [`KEY_ENV`] says so,
    /// `None` when the variable is unset (a process started by hand).
    pub fn from_launch() -> Result<Option<Self>, LaunchKeyError> {
        match std::env::var(KEY_ENV) {
            Err(_) => Ok(None),
            Ok(v) if v == KEY_FROM_STDIN => {
                let mut line = String::new();
                std::io::stdin()
                    .read_line(&mut line)
                    .map_err(LaunchKeyError::Stdin)?;
                Self::from_hex(&line).map(Some)
            }
            Ok(_) => Err(LaunchKeyError::BadEnv),
        }
    }

    fn hasher(&self, tag: u8) -> SipHasher24 {
        let mut h = SipHasher24::new_with_key(&self.0);
        h.write_u8(tag);
        h
    }

    /// The tag of a command: every field but `mac`, torques of the used joints by bit pattern.
    pub fn command_mac(&self, c: &JointCommand) -> u64 {
        let mut h = self.hasher(TAG_COMMAND);
        for v in [
            c.seq,
            c.publish_mono_ns,
            c.state_seq,
            c.state_stamp_ns,
            c.state_publish_mono_ns,
            c.compute_ns,
            c.spin_until_mono_ns,
        ] {
            h.write_u64(v);
        }
        h.write_u32(c.n_joints);
        h.write_u32(c.law);
        h.write_u32(c.limited);
        for t in &c.tau[..c.n()] {
            h.write_u64(t.to_bits());
        }
        h.finish()
    }

    /// The tag of an operator request: every field but `mac`.
    pub fn operator_mac(&self, r: &OperatorRequest) -> u64 {
        let mut h = self.hasher(TAG_OPERATOR);
        h.write_u64(r.seq);
        h.write_u64(r.publish_mono_ns);
        h.write_u32(r.command);
        h.write_u32(r.reserved);
        h.finish()
    }

    /// The tag of a live-tuning request: every field but `mac`.
    pub fn tuning_mac(&self, r: &TuningRequest) -> u64 {
        let mut h = self.hasher(TAG_TUNING);
        h.write_u64(r.seq);
        h.write_u64(r.publish_mono_ns);
        h.write_u64(r.at_stamp_ns);
        h.write_u32(r.kind);
        h.write_u32(r.reserved);
        h.write(&r.text);
        h.finish()
    }

    /// Sets `r.mac` to its tag.
    pub fn sign_tuning(&self, r: &mut TuningRequest) {
        r.mac = self.tuning_mac(r);
    }

    /// True if `r` carries this key's tag.
    pub fn verify_tuning(&self, r: &TuningRequest) -> bool {
        r.mac == self.tuning_mac(r)
    }

    /// Sets `c.mac` to its tag.
    pub fn sign_command(&self, c: &mut JointCommand) {
        c.mac = self.command_mac(c);
    }

    /// Sets `r.mac` to its tag.
    pub fn sign_operator(&self, r: &mut OperatorRequest) {
        r.mac = self.operator_mac(r);
    }

    /// True if `c` carries this key's tag.
    pub fn verify_command(&self, c: &JointCommand) -> bool {
        c.mac == self.command_mac(c)
    }

    /// True if `r` carries this key's tag.
    pub fn verify_operator(&self, r: &OperatorRequest) -> bool {
        r.mac == self.operator_mac(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ControlLaw, OperatorCommand};

    fn key(b: u8) -> LaunchKey {
        LaunchKey::from_bytes([b; 16])
    }

    fn command() -> JointCommand {
        let mut c = JointCommand::zeroed(6, ControlLaw::Rbf);
        c.seq = 41;
        c.state_seq = 40;
        c.tau[..6].copy_from_slice(&[1.0, -2.0, 3.0, 0.5, 0.25, -0.125]);
        c
    }

    #[test]
    fn a_signed_command_verifies_under_its_key_only() {
        let mut c = command();
        key(7).sign_command(&mut c);
        assert!(key(7).verify_command(&c));
        assert!(!key(8).verify_command(&c));
        let mut unsigned = c;
        unsigned.mac = 0;
        assert!(!key(7).verify_command(&unsigned));
    }

    #[test]
    fn every_field_the_receiver_acts_on_is_covered() {
        let k = key(3);
        let mut c = command();
        k.sign_command(&mut c);
        let edits: [fn(&mut JointCommand); 11] = [
            |c| c.seq += 1,
            |c| c.publish_mono_ns += 1,
            |c| c.state_seq += 1,
            |c| c.state_stamp_ns += 1,
            |c| c.state_publish_mono_ns += 1,
            |c| c.compute_ns += 1,
            |c| c.spin_until_mono_ns += 1,
            |c| c.n_joints -= 1,
            |c| c.law += 1,
            |c| c.limited ^= 1,
            |c| c.tau[5] = f64::from_bits(c.tau[5].to_bits() ^ 1),
        ];
        for (i, edit) in edits.iter().enumerate() {
            let mut forged = c;
            edit(&mut forged);
            assert!(!k.verify_command(&forged), "edit {i} kept the tag valid");
        }
    }

    #[test]
    fn a_command_tag_is_not_an_operator_tag() {
        let k = key(5);
        let mut r = OperatorRequest::new(1, OperatorCommand::Enable);
        k.sign_operator(&mut r);
        assert!(k.verify_operator(&r));
        let mut r2 = r;
        r2.command = OperatorCommand::Reset as u32;
        assert!(!k.verify_operator(&r2));
        // The same numbers hashed as a command give another tag.
        let mut c = JointCommand::zeroed(0, ControlLaw::Pd);
        c.seq = r.seq;
        c.publish_mono_ns = r.publish_mono_ns;
        assert_ne!(k.command_mac(&c), r.mac);
    }

    #[test]
    fn a_tuning_request_verifies_under_its_key_only_and_covers_its_text() {
        let k = key(9);
        let mut r = TuningRequest::new(crate::TuningKind::Set, "lambda=30", 0).unwrap();
        r.seq = 4;
        k.sign_tuning(&mut r);
        assert!(k.verify_tuning(&r));
        assert!(!key(1).verify_tuning(&r));
        let edits: [fn(&mut TuningRequest); 5] = [
            |r| r.seq += 1,
            |r| r.at_stamp_ns += 1,
            |r| r.kind = 2,
            |r| r.text[7] = b'9',
            |r| r.publish_mono_ns += 1,
        ];
        for (i, edit) in edits.iter().enumerate() {
            let mut forged = r;
            edit(&mut forged);
            assert!(!k.verify_tuning(&forged), "edit {i} kept the tag valid");
        }
    }

    #[test]
    fn hex_round_trip_and_malformed_keys() {
        let k = LaunchKey::from_bytes(*b"0123456789abcdef");
        assert_eq!(
            LaunchKey::from_hex(&format!(" {}\n", k.to_hex())).unwrap(),
            k
        );
        for bad in [
            "",
            "00",
            &"g".repeat(32),
            &"0".repeat(33),
            "é".repeat(16).as_str(),
        ] {
            assert!(
                matches!(LaunchKey::from_hex(bad), Err(LaunchKeyError::Malformed)),
                "{bad:?}"
            );
        }
        assert_eq!(format!("{k:?}"), "LaunchKey(..)");
    }

    #[test]
    fn generated_keys_differ() {
        assert_ne!(
            LaunchKey::generate().unwrap(),
            LaunchKey::generate().unwrap()
        );
    }
}
