//! ROS 2 CDR, little-endian (XCDR1, "CDR_LE"): the byte layout of every recorded message.
//!
//! A message is the 4-byte encapsulation header `00 01 00 00`, then its fields in order. Every
//! primitive is aligned to its own size (1, 2, 4 or 8 bytes), counted from the first byte after
//! the header; padding bytes are zero. A sequence (`T[]`) is a `uint32` element count, then the
//! elements; a string is a `uint32` length that counts the closing NUL, the UTF-8 bytes and the
//! NUL. A nested message adds no alignment of its own. This is what rmw_fastrtps writes and
//! what Foxglove and the `mcap` tools decode with a `ros2msg` schema.

/// The encapsulation header of a little-endian plain-CDR payload.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why a message's bytes could not be decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// The payload does not start with the CDR_LE header.
    #[error("not a little-endian CDR payload (header {0:02x?})")]
    BadHeader(Vec<u8>),
    /// The payload ended inside field `field`.
    #[error("payload ends inside field '{field}' at byte {at}")]
    UnexpectedEnd {
        /// The field being read.
        field: &'static str,
        /// The offset (from the start of the payload) where more bytes were needed.
        at: usize,
    },
    /// A sequence holds more elements than the wire struct has room for.
    #[error("field '{field}' holds {len} elements, at most {capacity} fit")]
    TooLong {
        /// The field.
        field: &'static str,
        /// Elements in the payload.
        len: usize,
        /// Capacity of the wire struct.
        capacity: usize,
    },
    /// A sequence's length disagrees with the counts decoded before it.
    #[error("field '{field}' holds {len} elements, the counts before it say {expected}")]
    LengthMismatch {
        /// The field.
        field: &'static str,
        /// Elements in the payload.
        len: usize,
        /// Elements the counts call for.
        expected: usize,
    },
    /// A string is not NUL-terminated UTF-8.
    #[error("field '{0}' is not a NUL-terminated UTF-8 string")]
    BadString(&'static str),
    /// Bytes are left over after the last field (the schema does not match).
    #[error("{0} bytes left after the last field")]
    Trailing(usize),
    /// A JSON-encoded message (old recordings) is malformed or misses a field.
    #[error("JSON message: {0}")]
    Json(String),
}

/// A primitive CDR value: its ROS 2 type name and its little-endian bytes.
pub trait Primitive: Copy {
    /// The ROS 2 `.msg` type name (`uint64`, `float64`, …).
    const ROS: &'static str;
    /// Size and alignment, bytes.
    const SIZE: usize;
    /// Appends the little-endian bytes.
    fn put_le(self, out: &mut Vec<u8>);
    /// Reads from exactly [`Primitive::SIZE`] bytes.
    fn from_le(b: &[u8]) -> Self;
}

macro_rules! primitive {
    ($($t:ty => $ros:literal),* $(,)?) => {$(
        impl Primitive for $t {
            const ROS: &'static str = $ros;
            const SIZE: usize = std::mem::size_of::<$t>();
            #[inline]
            fn put_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            #[inline]
            fn from_le(b: &[u8]) -> Self {
                <$t>::from_le_bytes(b.try_into().expect("SIZE bytes"))
            }
        }
    )*};
}
primitive!(u8 => "uint8", u16 => "uint16", u32 => "uint32", u64 => "uint64",
    i32 => "int32", i64 => "int64", f32 => "float32", f64 => "float64");

/// Appends one CDR_LE message to a buffer (see the module doc).
#[derive(Debug)]
pub struct CdrWriter<'a> {
    out: &'a mut Vec<u8>,
    /// Offset of the first byte after the header: alignment counts from here.
    origin: usize,
}

impl<'a> CdrWriter<'a> {
    /// Starts a message at the end of `out`: writes the header.
    pub fn new(out: &'a mut Vec<u8>) -> Self {
        out.extend_from_slice(&CDR_LE_HEADER);
        let origin = out.len();
        CdrWriter { out, origin }
    }

    #[inline]
    fn align(&mut self, size: usize) {
        let pad = (size - (self.out.len() - self.origin) % size) % size;
        self.out.resize(self.out.len() + pad, 0);
    }

    /// A primitive, aligned to its size.
    #[inline]
    pub fn put<T: Primitive>(&mut self, v: T) {
        self.align(T::SIZE);
        v.put_le(self.out);
    }

    /// A sequence length (`uint32`).
    #[inline]
    pub fn put_len(&mut self, n: usize) {
        self.put(u32::try_from(n).expect("a recorded sequence holds < 2^32 elements"));
    }

    /// A sequence of primitives: its length, then the elements.
    #[inline]
    pub fn put_seq<T: Primitive>(&mut self, v: &[T]) {
        self.put_len(v.len());
        if let Some(first) = v.first() {
            self.put(*first);
            self.out.reserve(v.len().saturating_sub(1) * T::SIZE);
            for x in &v[1..] {
                x.put_le(self.out);
            }
        }
    }

    /// A string: its length with the NUL, the bytes, the NUL.
    #[inline]
    pub fn put_str(&mut self, s: &str) {
        self.put_len(s.len() + 1);
        self.out.extend_from_slice(s.as_bytes());
        self.out.push(0);
    }
}

/// Reads one CDR_LE message (see the module doc).
#[derive(Debug)]
pub struct CdrReader<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> CdrReader<'a> {
    /// Checks the header of `bytes` and starts reading after it.
    pub fn new(bytes: &'a [u8]) -> Result<Self, DecodeError> {
        match bytes {
            [0x00, 0x01, _, _, rest @ ..] => Ok(CdrReader { data: rest, pos: 0 }),
            _ => Err(DecodeError::BadHeader(bytes[..bytes.len().min(4)].to_vec())),
        }
    }

    /// `n` bytes at the current position, aligned to `align`.
    #[inline]
    fn take(
        &mut self,
        align: usize,
        n: usize,
        field: &'static str,
    ) -> Result<&'a [u8], DecodeError> {
        let start = self.pos.next_multiple_of(align);
        let end = start.checked_add(n).filter(|e| *e <= self.data.len());
        let end = end.ok_or(DecodeError::UnexpectedEnd {
            field,
            at: start + 4,
        })?;
        self.pos = end;
        Ok(&self.data[start..end])
    }

    /// A primitive of field `field`.
    #[inline]
    pub fn get<T: Primitive>(&mut self, field: &'static str) -> Result<T, DecodeError> {
        Ok(T::from_le(self.take(T::SIZE, T::SIZE, field)?))
    }

    /// A primitive of field `field` appended to a message after recordings existed: `None`
    /// when the message ends before it (a recording made before it was added).
    #[inline]
    pub fn get_appended<T: Primitive>(
        &mut self,
        field: &'static str,
    ) -> Result<Option<T>, DecodeError> {
        let start = self.pos.next_multiple_of(T::SIZE);
        if start + T::SIZE > self.data.len() {
            return Ok(None);
        }
        self.get(field).map(Some)
    }

    /// A sequence length of field `field`, at most `capacity`.
    #[inline]
    pub fn get_len(&mut self, field: &'static str, capacity: usize) -> Result<usize, DecodeError> {
        let len = self.get::<u32>(field)? as usize;
        if len > capacity {
            return Err(DecodeError::TooLong {
                field,
                len,
                capacity,
            });
        }
        Ok(len)
    }

    /// A sequence of primitives into the front of `dst`; returns its length.
    #[inline]
    pub fn get_seq<T: Primitive>(
        &mut self,
        field: &'static str,
        dst: &mut [T],
    ) -> Result<usize, DecodeError> {
        let n = self.get_len(field, dst.len())?;
        if n > 0 {
            let bytes = self.take(T::SIZE, n * T::SIZE, field)?;
            for (d, b) in dst.iter_mut().zip(bytes.chunks_exact(T::SIZE)) {
                *d = T::from_le(b);
            }
        }
        Ok(n)
    }

    /// A string of field `field`.
    pub fn get_str(&mut self, field: &'static str) -> Result<&'a str, DecodeError> {
        let n = self.get_len(field, usize::MAX)?;
        let bytes = self.take(1, n, field)?;
        match bytes.split_last() {
            Some((0, text)) => std::str::from_utf8(text).map_err(|_| DecodeError::BadString(field)),
            _ => Err(DecodeError::BadString(field)),
        }
    }

    /// Fails unless every byte was read (padding to 4 bytes at the end is allowed, as some
    /// writers pad the payload to a multiple of 4).
    pub fn finish(&self) -> Result<(), DecodeError> {
        let left = self.data.len() - self.pos;
        if left == 0 || (left < 4 && self.data.len() % 4 == 0) {
            Ok(())
        } else {
            Err(DecodeError::Trailing(left))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_are_aligned_to_their_size_after_the_header() {
        let mut buf = Vec::new();
        let mut w = CdrWriter::new(&mut buf);
        w.put(1u32);
        w.put(2.0f64);
        w.put_str("ab");
        w.put_seq(&[3.0f64]);
        let want: Vec<u8> = [
            &CDR_LE_HEADER[..],
            &1u32.to_le_bytes(),
            &[0; 4],
            &2.0f64.to_le_bytes(),
            &3u32.to_le_bytes(),
            b"ab\0",
            &[0; 1],
            &1u32.to_le_bytes(),
            &[0; 4],
            &3.0f64.to_le_bytes(),
        ]
        .concat();
        assert_eq!(buf, want);
        let mut r = CdrReader::new(&buf).unwrap();
        assert_eq!(r.get::<u32>("a").unwrap(), 1);
        assert_eq!(r.get::<f64>("b").unwrap(), 2.0);
        assert_eq!(r.get_str("c").unwrap(), "ab");
        let mut d = [0.0; 2];
        assert_eq!(r.get_seq("d", &mut d).unwrap(), 1);
        assert_eq!(d[0], 3.0);
        r.finish().unwrap();
    }

    #[test]
    fn a_short_or_foreign_payload_is_refused_with_the_field() {
        assert!(matches!(
            CdrReader::new(&[0, 0, 0, 0]),
            Err(DecodeError::BadHeader(_))
        ));
        let mut r = CdrReader::new(&[0, 1, 0, 0, 1, 2]).unwrap();
        let e = r.get::<u32>("seq").unwrap_err();
        assert_eq!(
            e,
            DecodeError::UnexpectedEnd {
                field: "seq",
                at: 4
            }
        );
        let mut buf = Vec::new();
        CdrWriter::new(&mut buf).put_seq(&[1.0f64, 2.0, 3.0]);
        let mut small = [0.0; 2];
        let e = CdrReader::new(&buf)
            .unwrap()
            .get_seq("q", &mut small)
            .unwrap_err();
        assert!(
            matches!(
                e,
                DecodeError::TooLong {
                    len: 3,
                    capacity: 2,
                    ..
                }
            ),
            "{e}"
        );
    }
}
