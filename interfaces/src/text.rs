//! Fixed-size, NUL-padded text fields for messages (process names, counter names).

/// Copies `s` into a NUL-padded byte array, truncating at a character boundary if too long.
pub fn to_fixed<const N: usize>(s: &str) -> [u8; N] {
    let mut out = [0u8; N];
    let mut end = s.len().min(N);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    out[..end].copy_from_slice(&s.as_bytes()[..end]);
    out
}

/// Reads a NUL-padded byte array back as text (invalid UTF-8 becomes `?`).
pub fn from_fixed(bytes: &[u8]) -> &str {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    std::str::from_utf8(&bytes[..end]).unwrap_or("?")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_text_round_trips_and_truncates() {
        let a: [u8; 8] = to_fixed("plant");
        assert_eq!(from_fixed(&a), "plant");
        let b: [u8; 4] = to_fixed("controller");
        assert_eq!(from_fixed(&b), "cont");
        let c: [u8; 3] = to_fixed("τab");
        assert_eq!(from_fixed(&c), "τa");
    }
}
