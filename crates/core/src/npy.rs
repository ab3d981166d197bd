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
    header(shape, "<f4")
}

/// The header of a C-order array of `shape` with NumPy type string `descr` (`<f4`, `<f8`).
fn header(shape: &[usize], descr: &str) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let tuple = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {tuple}, }}");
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
    parse_header_of(bytes, &["<f4"]).map(|(h, _)| h)
}

/// Parses the header at the start of `bytes`, accepting the type strings `accepted`; returns
/// the header and the type string found.
fn parse_header_of(
    bytes: &[u8],
    accepted: &[&'static str],
) -> Result<(Header, &'static str), String> {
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
    let Some(descr) = accepted
        .iter()
        .find(|d| dict.contains(&format!("'descr': '{d}'")))
    else {
        return Err(format!(
            "unsupported array type in header {:?}: expected {}",
            dict.trim(),
            accepted
                .iter()
                .map(|d| match *d {
                    "<f4" => "little-endian f32 ('<f4')",
                    _ => "little-endian f64 ('<f8')",
                })
                .collect::<Vec<_>>()
                .join(" or ")
        ));
    };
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
    Ok((
        Header {
            shape,
            data_offset: end,
        },
        descr,
    ))
}

/// Reads a whole `.npy` array of little-endian f32 or f64 values (C order) as f64, with its
/// shape: for small arrays handed to filum by scripts (directions, uniform numbers).
pub fn read_f64(bytes: &[u8]) -> Result<(Vec<usize>, Vec<f64>), String> {
    let (h, descr) = parse_header_of(bytes, &["<f4", "<f8"])?;
    let width = if descr == "<f4" { 4 } else { 8 };
    let n = h
        .shape
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or("npy shape overflows")?;
    let data = &bytes[h.data_offset..];
    let need = n.checked_mul(width).ok_or("npy shape overflows")?;
    if data.len() != need {
        return Err(format!(
            "{} bytes of data where shape {:?} needs {need}",
            data.len(),
            h.shape
        ));
    }
    let values = if width == 4 {
        data.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64)
            .collect()
    } else {
        data.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect()
    };
    Ok((h.shape, values))
}

/// Writes a complete `.npy` file of f64 values to `w`.
pub fn write_f64<W: Write>(w: &mut W, shape: &[usize], data: &[f64]) -> std::io::Result<()> {
    assert_eq!(
        shape.iter().product::<usize>(),
        data.len(),
        "npy shape does not match data"
    );
    w.write_all(&header(shape, "<f8"))?;
    for v in data {
        w.write_all(&v.to_le_bytes())?;
    }
    Ok(())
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

    #[test]
    fn f64_and_f32_arrays_read_back_as_f64() {
        let v = [0.1, -2.5e-300, f64::MAX, 1.0 / 3.0, 0.0, -0.0];
        let mut b = Vec::new();
        write_f64(&mut b, &[2, 3], &v).unwrap();
        let (shape, back) = read_f64(&b).unwrap();
        assert_eq!(shape, [2, 3]);
        assert_eq!(
            back.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            v.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        let mut b = Vec::new();
        write_f32(&mut b, &[3], &[0.1f32, 2.0, -7.5]).unwrap();
        assert_eq!(read_f64(&b).unwrap().1, [0.1f32 as f64, 2.0, -7.5]);
        b.pop();
        assert!(
            read_f64(&b).unwrap_err().contains("needs 12"),
            "short data is named"
        );
        let mut b = header(&[2], "<i8");
        b.extend_from_slice(&[0; 16]);
        let e = read_f64(&b).unwrap_err();
        assert!(e.contains("'<f4'") && e.contains("'<f8'"), "{e}");
        // The table reader still takes f32 only.
        let mut b = Vec::new();
        write_f64(&mut b, &[1], &[1.0]).unwrap();
        assert!(parse_header(&b).unwrap_err().contains("('<f4')"));
    }
}
