//! Just enough of NumPy's `.npy` format (version 1.0) for filum's files.
//!
//! Written by hand rather than with `ndarray-npy` because the table file is an `.npy` array
//! followed by a metadata trailer (see [`crate::file`]): we need the exact header length to
//! memory-map the data ourselves and to check truncation, which that crate does not expose.
//! Format reference: numpy/lib/format.py (magic `\x93NUMPY`, version, u16 header length,
//! a Python dict literal padded with spaces to a 64-byte boundary, ending in a newline).

use std::io::Write;

/// The six magic bytes every `.npy` file starts with.
pub const MAGIC: &[u8; 6] = b"\x93NUMPY";

/// The header (magic, version, length, dict) for a little-endian f32 C-order array of `shape`,
/// padded so that the data starts on a 64-byte boundary.
pub fn header_f32(shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let tuple = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {tuple}, }}");
    let unpadded = MAGIC.len() + 2 + 2 + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    dict.extend(std::iter::repeat_n(' ', pad));
    dict.push('\n');
    let mut out = Vec::with_capacity(unpadded + pad);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out
}

/// A parsed `.npy` header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Header {
    /// The array's shape.
    pub shape: Vec<usize>,
    /// Byte offset where the data starts.
    pub data_offset: usize,
}

/// Parses the header at the start of `bytes`; only `<f4`, C order, is accepted.
pub fn parse_header(bytes: &[u8]) -> Result<Header, String> {
    if bytes.len() >= 6 && &bytes[..6] == MAGIC && bytes.len() < 10 {
        return Err(format!(
            "truncated: {} bytes, shorter than a .npy header (10 bytes at least)",
            bytes.len()
        ));
    }
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err("bad magic: not a NumPy .npy array (nor a filum table)".into());
    }
    let (major, _minor) = (bytes[6], bytes[7]);
    let (len, start) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err("truncated .npy header".into());
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        v => return Err(format!("unknown .npy version {v}")),
    };
    let end = start + len;
    if bytes.len() < end {
        return Err(format!(
            "truncated: .npy header needs {end} bytes, file has {}",
            bytes.len()
        ));
    }
    let dict = std::str::from_utf8(&bytes[start..end]).map_err(|_| "npy header is not text")?;
    if !dict.contains("'descr': '<f4'") {
        return Err(format!(
            "unsupported array type in header {:?}: filum stores little-endian f32 ('<f4')",
            dict.trim()
        ));
    }
    if !dict.contains("'fortran_order': False") {
        return Err("array is in Fortran order: filum stores C (row-major) order".into());
    }
    let s = dict.find("'shape':").ok_or("npy header has no shape")?;
    let open = dict[s..].find('(').ok_or("npy header shape is malformed")? + s;
    let close = dict[open..]
        .find(')')
        .ok_or("npy header shape is malformed")?
        + open;
    let shape = dict[open + 1..close]
        .split(',')
        .map(str::trim)
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<usize>()
                .map_err(|_| format!("npy header shape has a bad dimension {t:?}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Header {
        shape,
        data_offset: end,
    })
}

/// Writes a complete `.npy` file of f32 values to `w`.
pub fn write_f32<W: Write>(w: &mut W, shape: &[usize], data: &[f32]) -> std::io::Result<()> {
    assert_eq!(
        shape.iter().product::<usize>(),
        data.len(),
        "npy shape does not match data"
    );
    w.write_all(&header_f32(shape))?;
    write_f32_data(w, data)
}

/// Writes f32 values as little-endian bytes.
pub fn write_f32_data<W: Write>(w: &mut W, data: &[f32]) -> std::io::Result<()> {
    #[cfg(target_endian = "little")]
    {
        w.write_all(bytemuck::cast_slice(data))
    }
    #[cfg(not(target_endian = "little"))]
    {
        for v in data {
            w.write_all(&v.to_le_bytes())?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_aligned_and_parses() {
        for shape in [vec![3usize], vec![18, 36, 18, 36, 3], vec![1000, 4]] {
            let h = header_f32(&shape);
            assert_eq!(h.len() % 64, 0);
            let p = parse_header(&h).unwrap();
            assert_eq!(p.shape, shape);
            assert_eq!(p.data_offset, h.len());
        }
    }

    #[test]
    fn rejects_other_dtypes() {
        let mut h = header_f32(&[2, 2]);
        let s = String::from_utf8(h.clone()).unwrap_or_default();
        let _ = s;
        let pos = h.windows(3).position(|w| w == b"<f4").unwrap();
        h[pos + 2] = b'8';
        assert!(parse_header(&h).unwrap_err().contains("unsupported"));
        assert!(parse_header(b"hello world")
            .unwrap_err()
            .contains("bad magic"));
        assert!(parse_header(b"\x93NUMPY\x01")
            .unwrap_err()
            .contains("truncated: 7 bytes"));
    }
}
