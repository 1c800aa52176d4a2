//! The recording format: [`record_message!`] turns ONE field list per message into its ROS 2
//! `.msg` schema, its CDR encoder and decoder, and the decoder of its old JSON form.
//!
//! A field is `name: kind`, with its doc comment as the schema line's `#` comment. The kinds
//! (each a few lines of [`__field!`](crate::__field)):
//!
//! | kind | `.msg` type | wire struct field |
//! |---|---|---|
//! | `u32`, `u64`, `f64` | `uint32`, `uint64`, `float64` | the same scalar |
//! | `u64(optional)` | `uint64` | a scalar some old JSON recordings lack (decoded as the `new` value) |
//! | `u32(appended)` | `uint32` | a last field added after recordings existed: recordings that lack it (CDR or JSON) decode it as the `new` value |
//! | `count(MAX)` | `uint32` | a count, clamped to `MAX` when decoded |
//! | `cut(len)` | `float64[]` | a fixed array, cut to the message's `len` field (e.g. `n_joints`) |
//! | `text` | `string` | NUL-padded fixed bytes |
//! | `derived(\|m\| expr)` | `string` | nothing: written for the reader's sake, skipped when decoded |
//! | `nested(Type, \|m\| iter)` | `pkg/Type[]` | a fixed array of another [`CdrFields`] struct; written: the items of `iter` |
//! | `quintics(segments, joints)` | `float64[]` | `[segment][joint][k]` coefficients, cut to both counts |
//!
//! Old recordings (before the CDR format) hold each message as a JSON object with the same
//! field names; [`Recordable::decode_json`] reads them from the same field list.

use crate::cdr::{CdrReader, CdrWriter, DecodeError, Primitive};
#[doc(hidden)]
pub use arm_interfaces::text::{from_fixed, to_fixed};
#[doc(hidden)]
pub use serde_json::Value;

/// The MCAP profile written in the header (empty: the file is not a rosbag2 bag).
pub const PROFILE: &str = "";
/// The library name written in the header.
pub const LIBRARY: &str = "rbf-arm arm-recording";
/// The channels' message encoding.
pub const MESSAGE_ENCODING: &str = "cdr";
/// The schemas' encoding.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// The message encoding of recordings made before the CDR format.
pub const LEGACY_MESSAGE_ENCODING: &str = "json";

/// A struct recorded field by field: implemented by [`record_struct!`] / [`record_message!`].
pub trait CdrFields: Sized {
    /// The ROS 2 type name (`rbf_arm/msg/JointState`; `rbf_arm/Counter` for a nested one).
    const SCHEMA_NAME: &'static str;
    /// The `.msg` lines of its own fields; nested types used are appended to `nested` as
    /// `(name, definition)` once each.
    fn definition(nested: &mut Vec<(&'static str, String)>) -> String;
    /// Writes the fields.
    fn put_fields(&self, w: &mut CdrWriter<'_>);
    /// Reads the fields.
    fn take_fields(r: &mut CdrReader<'_>) -> Result<Self, DecodeError>;
    /// Reads the old JSON form (an object with the same field names).
    fn from_json(v: &Value) -> Result<Self, DecodeError>;
}

/// A wire message that is recorded on its own channel.
pub trait Recordable: CdrFields {
    /// The MCAP topic (the iceoryx2 service name).
    const TOPIC: &'static str;
    /// The message's publish stamp (`CLOCK_MONOTONIC`, ns), if it carries one.
    fn publish_stamp_ns(&self) -> Option<u64>;
    /// The sequence number the recorder uses to detect lost samples, and the key of its sender
    /// (messages of one sender are numbered +1 each); `None` if gaps are not losses.
    fn sequence(&self) -> Option<(u64, u64)>;

    /// The full `ros2msg` schema: the message's fields, then each nested type after a line of
    /// `=` and `MSG: name`.
    fn schema_text() -> String {
        let mut nested = Vec::new();
        let mut s = Self::definition(&mut nested);
        for (name, def) in nested {
            s.push_str(&"=".repeat(80));
            s.push_str("\nMSG: ");
            s.push_str(name);
            s.push('\n');
            s.push_str(&def);
        }
        s
    }
    /// Appends the CDR_LE bytes of the message to `out`.
    fn encode(&self, out: &mut Vec<u8>) {
        self.put_fields(&mut CdrWriter::new(out));
    }
    /// The message back from its CDR_LE bytes.
    fn decode(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut r = CdrReader::new(bytes)?;
        let m = Self::take_fields(&mut r)?;
        r.finish()?;
        Ok(m)
    }
    /// The message back from the JSON text of an old recording.
    fn decode_json(bytes: &[u8]) -> Result<Self, DecodeError> {
        let v: Value =
            serde_json::from_slice(bytes).map_err(|e| DecodeError::Json(e.to_string()))?;
        Self::from_json(&v)
    }
}

/// Appends the `.msg` line `ros name  # doc` to `s`.
pub fn push_line(s: &mut String, ros: &str, name: &str, doc: &[&str]) {
    s.push_str(ros);
    s.push(' ');
    s.push_str(name);
    let doc: Vec<&str> = doc
        .iter()
        .map(|d| d.trim())
        .filter(|d| !d.is_empty())
        .collect();
    if !doc.is_empty() {
        s.push_str("  # ");
        s.push_str(&doc.join(" "));
    }
    s.push('\n');
}

/// The `.msg` type of a sequence of `N`, registering `N`'s definition once in `nested`.
pub fn nested_type<N: CdrFields>(nested: &mut Vec<(&'static str, String)>) -> String {
    if !nested.iter().any(|(n, _)| *n == N::SCHEMA_NAME) {
        let def = N::definition(nested);
        nested.push((N::SCHEMA_NAME, def));
    }
    format!("{}[]", N::SCHEMA_NAME)
}

/// The length of `a` cut to `len` elements.
#[inline]
pub fn cut_len<T>(a: &[T], len: u32) -> usize {
    (len as usize).min(a.len())
}

/// Writes the first `segments × joints` quintics, flattened `[segment][joint][k]`.
pub fn put_quintics<const K: usize, const J: usize>(
    w: &mut CdrWriter<'_>,
    c: &[[[f64; K]; J]],
    segments: u32,
    joints: u32,
) {
    let (ns, nj) = (cut_len(c, segments), (joints as usize).min(J));
    w.put_len(ns * nj * K);
    for seg in &c[..ns] {
        for q in &seg[..nj] {
            for x in q {
                w.put(*x);
            }
        }
    }
}

/// Reads what [`put_quintics`] wrote, given the counts already decoded.
pub fn take_quintics<const K: usize, const J: usize>(
    r: &mut CdrReader<'_>,
    field: &'static str,
    c: &mut [[[f64; K]; J]],
    segments: u32,
    joints: u32,
) -> Result<(), DecodeError> {
    let (ns, nj) = (cut_len(c, segments), (joints as usize).min(J));
    let expected = ns * nj * K;
    let len = r.get_len(field, usize::MAX)?;
    if len != expected {
        return Err(DecodeError::LengthMismatch {
            field,
            len,
            expected,
        });
    }
    for seg in &mut c[..ns] {
        for q in &mut seg[..nj] {
            for x in q.iter_mut() {
                *x = r.get(field)?;
            }
        }
    }
    Ok(())
}

/// A number of an old JSON recording.
pub trait JsonNumber: Primitive {
    /// The value, if `v` holds one of this type (`null` is NaN for floats: JSON has no NaN).
    fn from_json(v: &Value) -> Option<Self>;
}
impl JsonNumber for u32 {
    fn from_json(v: &Value) -> Option<Self> {
        v.as_u64().and_then(|x| x.try_into().ok())
    }
}
impl JsonNumber for u64 {
    fn from_json(v: &Value) -> Option<Self> {
        v.as_u64()
    }
}
impl JsonNumber for f64 {
    fn from_json(v: &Value) -> Option<Self> {
        if v.is_null() {
            Some(f64::NAN)
        } else {
            v.as_f64()
        }
    }
}

fn bad(field: &str, want: &str) -> DecodeError {
    DecodeError::Json(format!("field '{field}': expected {want}"))
}

/// Field `field` of the JSON object `v`.
pub fn json_field<'v>(v: &'v Value, field: &'static str) -> Result<&'v Value, DecodeError> {
    v.get(field).ok_or_else(|| bad(field, "a value (missing)"))
}

/// The number in field `field`.
pub fn json_number<T: JsonNumber>(v: &Value, field: &'static str) -> Result<T, DecodeError> {
    T::from_json(json_field(v, field)?).ok_or_else(|| bad(field, T::ROS))
}

/// The string in field `field`.
pub fn json_str<'v>(v: &'v Value, field: &'static str) -> Result<&'v str, DecodeError> {
    json_field(v, field)?
        .as_str()
        .ok_or_else(|| bad(field, "a string"))
}

/// The array in field `field`, at most `capacity` long.
pub fn json_array<'v>(
    v: &'v Value,
    field: &'static str,
    capacity: usize,
) -> Result<&'v [Value], DecodeError> {
    let a = json_field(v, field)?
        .as_array()
        .ok_or_else(|| bad(field, "an array"))?;
    if a.len() > capacity {
        return Err(DecodeError::TooLong {
            field,
            len: a.len(),
            capacity,
        });
    }
    Ok(a)
}

/// The numbers of array field `field` into the front of `dst`.
pub fn json_floats(v: &Value, field: &'static str, dst: &mut [f64]) -> Result<(), DecodeError> {
    let a = json_array(v, field, dst.len())?;
    for (d, x) in dst.iter_mut().zip(a) {
        *d = f64::from_json(x).ok_or_else(|| bad(field, "numbers"))?;
    }
    Ok(())
}

/// The nested arrays `[segment][joint][k]` of field `field` into `c`.
pub fn json_quintics<const K: usize, const J: usize>(
    v: &Value,
    field: &'static str,
    c: &mut [[[f64; K]; J]],
) -> Result<(), DecodeError> {
    let a = json_array(v, field, c.len())?;
    for (seg, sv) in c.iter_mut().zip(a) {
        let joints = sv
            .as_array()
            .filter(|a| a.len() <= J)
            .ok_or_else(|| bad(field, "segments of joints"))?;
        for (q, qv) in seg.iter_mut().zip(joints) {
            let ks = qv
                .as_array()
                .filter(|a| a.len() == K)
                .ok_or_else(|| bad(field, "coefficient arrays"))?;
            for (x, xv) in q.iter_mut().zip(ks) {
                *x = f64::from_json(xv).ok_or_else(|| bad(field, "numbers"))?;
            }
        }
    }
    Ok(())
}
