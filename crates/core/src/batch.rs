//! Batched queries of any [`Bcsdf`]: rows of Cartesian directions in, rows of numbers out, for
//! callers outside Rust (`filum eval`, the Python package, a Mitsuba plugin) that hand over a
//! million directions at once. Every caller goes through these functions, so a value is the
//! same bit for bit whichever door it came through.
//!
//! Directions are unit vectors in the fiber frame (docs/conventions.md): the axis is +z, `wi`
//! points towards the light, `wo` towards the viewer. Rows are independent, so the work is
//! split over rayon's threads without changing any value.

use crate::{Bcsdf, Dir, Error, Result, SampleError};
use rayon::prelude::*;
use std::path::Path;

/// How far from 1 a direction's length may be: f32 inputs normalised in single precision are
/// within 1e-7; anything further is a mistake (degrees passed as vectors, an unnormalised
/// half-vector), not rounding.
pub const UNIT_TOLERANCE: f64 = 1e-4;

/// Rows smaller than this stay on one thread (a rayon task costs about a microsecond).
const MIN_ROWS_PER_TASK: usize = 256;

/// The direction of row `row` of the array named `what`, checked to be a finite unit vector.
pub fn unit_dir(v: [f64; 3], what: &str, row: usize) -> Result<Dir> {
    checked(v).ok_or_else(|| {
        let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        Error::input(format!(
            "{what}[{row}] = ({}, {}, {}): not a unit vector (length {len}); directions are \
             unit vectors in the fiber frame",
            v[0], v[1], v[2]
        ))
    })
}

fn checked(v: [f64; 3]) -> Option<Dir> {
    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    (len.is_finite() && (len - 1.0).abs() <= UNIT_TOLERANCE)
        .then(|| Dir::from_vec(glam::DVec3::from_array(v)))
}

/// The error for the first row that is not a unit vector (rows are checked in parallel; the
/// message must not depend on which thread saw a bad row first).
fn first_bad(arrays: &[(&[[f64; 3]], &str)]) -> Error {
    for (rows, what) in arrays {
        for (k, v) in rows.iter().enumerate() {
            if let Err(e) = unit_dir(*v, what, k) {
                return e;
            }
        }
    }
    Error::input("a row that is not a unit vector")
}

fn same_length(a: usize, b: usize, what: &str) -> Result<()> {
    if a != b {
        return Err(Error::input(format!(
            "{what}: {a} rows against {b}: give one row of each per query"
        )));
    }
    Ok(())
}

/// `f` of every (wi, wo) pair of rows, in parallel, the directions checked on the way.
fn pairs<T: Send>(
    wi: &[[f64; 3]],
    wo: &[[f64; 3]],
    f: impl Fn(Dir, Dir) -> T + Sync,
) -> Result<Vec<T>> {
    same_length(wi.len(), wo.len(), "wi and wo")?;
    wi.par_iter()
        .zip(wo.par_iter())
        .with_min_len(MIN_ROWS_PER_TASK)
        .map(|(&i, &o)| Some(f(checked(i)?, checked(o)?)))
        .collect::<Option<Vec<T>>>()
        .ok_or_else(|| first_bad(&[(wi, "wi"), (wo, "wo")]))
}

fn rgb64(c: crate::Rgb) -> [f64; 3] {
    c.0.map(f64::from)
}

/// `f(wi, wo)` per channel for every row.
pub fn eval(b: &dyn Bcsdf, wi: &[[f64; 3]], wo: &[[f64; 3]]) -> Result<Vec<[f64; 3]>> {
    pairs(wi, wo, |i, o| rgb64(b.eval(i, o)))
}

/// The sampling density of `wo` given `wi` (1/sr) for every row.
pub fn pdf(b: &dyn Bcsdf, wi: &[[f64; 3]], wo: &[[f64; 3]]) -> Result<Vec<f64>> {
    pairs(wi, wo, |i, o| b.pdf(i, o))
}

/// `eval` and `pdf` together ([`Bcsdf::eval_pdf`]): f per channel, then the pdf.
pub fn eval_pdf(b: &dyn Bcsdf, wi: &[[f64; 3]], wo: &[[f64; 3]]) -> Result<Vec<[f64; 4]>> {
    pairs(wi, wo, |i, o| {
        let (f, p) = b.eval_pdf(i, o);
        let f = rgb64(f);
        [f[0], f[1], f[2], p]
    })
}

/// One sampled row: the outgoing direction, the weight `f / pdf` per channel, the pdf.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleRow {
    /// The sampled direction (the zero vector where nothing is scattered).
    pub wo: [f64; 3],
    /// `f(wi, wo) / pdf` per channel (zero where nothing is scattered).
    pub weight: [f64; 3],
    /// The density of `wo` (zero where nothing is scattered).
    pub pdf: f64,
}

/// Draws one outgoing direction per row from the uniform numbers `u` (each in [0, 1), used
/// as [`Bcsdf::sample`] uses them). An incoming direction from which nothing is scattered
/// gives a zero row, as a renderer treats an absorbed path; a representation that cannot
/// sample is an error.
pub fn sample(b: &dyn Bcsdf, wi: &[[f64; 3]], u: &[[f64; 3]]) -> Result<Vec<SampleRow>> {
    same_length(wi.len(), u.len(), "wi and u")?;
    if !b.flags().sampling {
        // Ask once, so the message is the representation's own.
        if let Err(e @ SampleError::Unsupported(_)) = b.sample(Dir::new(1.0, 0.0), [0.5; 3]) {
            return Err(Error::input(e.to_string()));
        }
    }
    if let Some((row, v)) = u
        .iter()
        .enumerate()
        .find(|(_, v)| !v.iter().all(|x| (0.0..1.0).contains(x)))
    {
        return Err(Error::input(format!(
            "u[{row}] = ({}, {}, {}): uniform numbers must lie in [0, 1)",
            v[0], v[1], v[2]
        )));
    }
    let rows: Option<Vec<Result<SampleRow>>> = wi
        .par_iter()
        .zip(u.par_iter())
        .with_min_len(MIN_ROWS_PER_TASK)
        .map(|(&i, &u)| {
            Some(match b.sample(checked(i)?, u) {
                Ok(s) => Ok(SampleRow {
                    wo: s.wo.to_vec().to_array(),
                    weight: rgb64(s.weight),
                    pdf: s.pdf,
                }),
                Err(SampleError::NoEnergy) => Ok(SampleRow {
                    wo: [0.0; 3],
                    weight: [0.0; 3],
                    pdf: 0.0,
                }),
                Err(e) => Err(Error::input(e.to_string())),
            })
        })
        .collect();
    rows.ok_or_else(|| first_bad(&[(wi, "wi")]))?
        .into_iter()
        .collect()
}

/// The directional albedo per channel for every row.
pub fn albedo(b: &dyn Bcsdf, wi: &[[f64; 3]]) -> Result<Vec<[f64; 3]>> {
    wi.par_iter()
        .with_min_len(MIN_ROWS_PER_TASK)
        .map(|&i| Some(rgb64(b.albedo(checked(i)?))))
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| first_bad(&[(wi, "wi")]))
}

/// A query over rows of numbers: what each row holds and what comes out of it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Query {
    /// Rows `wi_x wi_y wi_z wo_x wo_y wo_z` in, rows `f_r f_g f_b pdf` out.
    Eval,
    /// Rows `wi_x wi_y wi_z u0 u1 u2` (uniform numbers in [0, 1)) in, rows
    /// `wo_x wo_y wo_z weight_r weight_g weight_b pdf` out (zeros where nothing scatters).
    Sample,
    /// Rows `wi_x wi_y wi_z` in, rows `albedo_r albedo_g albedo_b` out.
    Albedo,
}

impl Query {
    /// Its name (`eval`, `sample`, `albedo`).
    pub fn name(self) -> &'static str {
        match self {
            Query::Eval => "eval",
            Query::Sample => "sample",
            Query::Albedo => "albedo",
        }
    }

    /// Numbers per input row, and the names of the output's columns.
    pub fn columns(self) -> (usize, &'static [&'static str]) {
        match self {
            Query::Eval => (6, &["f_r", "f_g", "f_b", "pdf"]),
            Query::Sample => (
                6,
                &[
                    "wo_x", "wo_y", "wo_z", "weight_r", "weight_g", "weight_b", "pdf",
                ],
            ),
            Query::Albedo => (3, &["albedo_r", "albedo_g", "albedo_b"]),
        }
    }

    /// Runs the query on `rows` (row-major, [`Query::columns`]' width each); returns the
    /// output rows, row-major.
    pub fn run(self, b: &dyn Bcsdf, rows: &[f64]) -> Result<Vec<f64>> {
        let (width, _) = self.columns();
        let triples = |first: usize| -> Vec<[f64; 3]> {
            rows.chunks_exact(width)
                .map(|r| [r[first], r[first + 1], r[first + 2]])
                .collect()
        };
        let wi = triples(0);
        Ok(match self {
            // eval and pdf apart, not eval_pdf: the values are those of the separate calls
            // (the Python package's `eval` and `pdf`), bit for bit.
            Query::Eval => {
                let wo = triples(3);
                let (f, p) = (eval(b, &wi, &wo)?, pdf(b, &wi, &wo)?);
                f.iter()
                    .zip(&p)
                    .flat_map(|(f, p)| [f[0], f[1], f[2], *p])
                    .collect()
            }
            Query::Sample => sample(b, &wi, &triples(3))?
                .iter()
                .flat_map(|s| {
                    [
                        s.wo[0],
                        s.wo[1],
                        s.wo[2],
                        s.weight[0],
                        s.weight[1],
                        s.weight[2],
                        s.pdf,
                    ]
                })
                .collect(),
            Query::Albedo => albedo(b, &wi)?.concat(),
        })
    }
}

/// Input arrays larger than this are refused (about 40 million f64 rows of six).
const MAX_INPUT_BYTES: u64 = 2 << 30;

/// Runs `query` on the rows of the `.npy` array at `input` (f32 or f64, N x width) and writes
/// the output rows as an f64 `.npy` array to `output`; returns the number of rows.
pub fn query_npy(b: &dyn Bcsdf, query: Query, input: &Path, output: &Path) -> Result<usize> {
    let (width, columns) = query.columns();
    let bytes = crate::file::read_input(input, MAX_INPUT_BYTES, "direction array")?;
    let (shape, rows) = crate::npy::read_f64(&bytes).map_err(|e| Error::bad_file(input, e))?;
    if shape.len() != 2 || shape[1] != width {
        return Err(Error::bad_file(
            input,
            format!("an array of shape {shape:?}; this query reads N x {width} rows"),
        ));
    }
    let out = query.run(b, &rows)?;
    let n = shape[0];
    crate::file::atomic_write(output, |w| {
        crate::npy::write_f64(w, &[n, columns.len()], &out)?;
        std::io::Write::flush(w)
    })?;
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BcsdfSample, Rgb};

    /// f = 1/(4 pi) everywhere (a lossless isotropic fiber), sampled uniformly.
    struct Isotropic;
    impl Bcsdf for Isotropic {
        fn eval(&self, _: Dir, _: Dir) -> Rgb {
            Rgb([1.0 / (4.0 * std::f32::consts::PI); 3])
        }
        fn sample(&self, wi: Dir, u: [f64; 3]) -> std::result::Result<BcsdfSample, SampleError> {
            let z = 1.0 - 2.0 * u[0];
            let wo = Dir::new(z.acos(), std::f64::consts::TAU * u[1]);
            BcsdfSample::from_eval(wo, self.eval(wi, wo), self.pdf(wi, wo))
        }
        fn pdf(&self, _: Dir, _: Dir) -> f64 {
            1.0 / (4.0 * std::f64::consts::PI)
        }
        fn albedo(&self, _: Dir) -> Rgb {
            Rgb([1.0; 3])
        }
    }

    #[test]
    fn rows_match_single_calls_whatever_the_batch_size() {
        let n = 2000;
        let wi: Vec<[f64; 3]> = (0..n)
            .map(|k| {
                Dir::new(0.1 + 3.0 * k as f64 / n as f64, k as f64)
                    .to_vec()
                    .to_array()
            })
            .collect();
        let u: Vec<[f64; 3]> = (0..n)
            .map(|k| {
                [
                    (k as f64 + 0.5) / n as f64,
                    ((k * 7) % n) as f64 / n as f64,
                    0.3,
                ]
            })
            .collect();
        let s = sample(&Isotropic, &wi, &u).unwrap();
        for k in [0, 17, n - 1] {
            let one = Isotropic
                .sample(Dir::from_vec(glam::DVec3::from_array(wi[k])), u[k])
                .unwrap();
            assert_eq!(s[k].wo, one.wo.to_vec().to_array());
            assert_eq!(s[k].pdf, one.pdf);
            assert_eq!(s[k].weight, rgb64(one.weight));
        }
        let wo: Vec<[f64; 3]> = s.iter().map(|r| r.wo).collect();
        let ep = eval_pdf(&Isotropic, &wi, &wo).unwrap();
        let p = pdf(&Isotropic, &wi, &wo).unwrap();
        let f = eval(&Isotropic, &wi, &wo).unwrap();
        for k in 0..n {
            assert_eq!(ep[k][3], p[k]);
            assert_eq!(ep[k][..3], f[k]);
        }
    }

    #[test]
    fn bad_rows_are_named() {
        let e = eval(
            &Isotropic,
            &[[0.0, 0.0, 1.0], [1.0, 1.0, 0.0]],
            &[[0.0, 0.0, 1.0]; 2],
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("wi[1]") && e.contains("not a unit vector"),
            "{e}"
        );
        let e = sample(&Isotropic, &[[0.0, 0.0, 1.0]], &[[0.5, 1.0, 0.0]])
            .unwrap_err()
            .to_string();
        assert!(e.contains("u[0]") && e.contains("[0, 1)"), "{e}");
        let e = pdf(&Isotropic, &[[0.0, 0.0, 1.0]], &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("1 rows against 0"), "{e}");
        let nan = albedo(&Isotropic, &[[f64::NAN, 0.0, 1.0]])
            .unwrap_err()
            .to_string();
        assert!(nan.contains("wi[0]"), "{nan}");
    }
}
