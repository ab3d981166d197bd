//! The native module of the `filum` Python package (`filum._filum`); the Python layer in
//! `python/filum/` turns keyword arguments into command lines and documents the API.
//!
//! It owns three things, each a thin door onto the Rust crates:
//! - `Bcsdf`: any BCSDF file opened by its content (`filum_render::bcsdf_file`), queried on
//!   NumPy batches through `filum_core::batch`, the same path as `filum eval`, so Python and the
//!   command line give the same values bit for bit. The GIL is released while Rust works.
//! - `run`: a `filum` command run in-process (`filum_cli::run_json`), returning its `--json`
//!   report; Ctrl-C in Python stops it the way SIGINT stops the binary.
//! - the mapping of filum's errors to the exceptions of `filum.errors`.
//!
//! Everything is behind the feature `extension` (maturin turns it on): without it the crate
//! is empty, so that the workspace builds and tests without a Python.

#![cfg(feature = "extension")]

use filum_core::{batch, Error as FilumError, SamplerKind};
use filum_render::bcsdf_file::{self, Loaded};
use numpy::ndarray::{Array1, Array2, ArrayView2, Axis};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayLike2};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::PyModule;
use std::path::PathBuf;
use std::time::Duration;

/// An exception of `filum.errors` by name, carrying `msg`.
fn filum_exception(py: Python<'_>, class: &str, msg: String) -> PyErr {
    match py.import("filum.errors").and_then(|m| m.getattr(class)) {
        Ok(cls) => match cls.call1((msg.clone(),)) {
            Ok(e) => PyErr::from_value(e),
            Err(e) => e,
        },
        // The package is broken (the module is missing): still say what went wrong.
        Err(_) => PyRuntimeError::new_err(msg),
    }
}

/// filum's error as a Python exception: bad input is `filum.InputError` (a `ValueError`),
/// a file the system cannot read or write `filum.FileError` (an `OSError`), an interrupt
/// `KeyboardInterrupt`.
fn to_py(py: Python<'_>, e: FilumError) -> PyErr {
    match e {
        FilumError::Input(m) => filum_exception(py, "InputError", m),
        e @ FilumError::Io { .. } => filum_exception(py, "FileError", e.to_string()),
        FilumError::Interrupted(m) => PyKeyboardInterrupt::new_err(m),
        e @ FilumError::Internal(_) => filum_exception(py, "Error", e.to_string()),
    }
}

fn rows3(a: ArrayView2<'_, f64>, what: &str) -> PyResult<Vec<[f64; 3]>> {
    if a.ncols() != 3 {
        return Err(PyTypeError::new_err(format!(
            "{what}: an array of shape {:?}; give N x 3 rows (unit vectors in the fiber frame)",
            a.shape()
        )));
    }
    if let Some(s) = a.as_slice() {
        return Ok(s.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect());
    }
    Ok(a.axis_iter(Axis(0)).map(|r| [r[0], r[1], r[2]]).collect())
}

fn array_n3(py: Python<'_>, rows: Vec<[f64; 3]>) -> Bound<'_, PyArray2<f64>> {
    let n = rows.len();
    let flat: Vec<f64> = rows.into_iter().flatten().collect();
    Array2::from_shape_vec((n, 3), flat)
        .expect("n x 3 values")
        .into_pyarray(py)
}

/// A fiber's scattering function (a table, a Gaussian-mixture model, an analytic fiber or a
/// family of mixtures), with the same `eval / sample / pdf / albedo` interface for all.
/// Directions are rows of unit vectors in the fiber frame: axis +z, `wi` towards the light,
/// `wo` towards the viewer.
#[pyclass(module = "filum", frozen)]
struct Bcsdf {
    loaded: Loaded,
    path: PathBuf,
}

impl Bcsdf {
    fn b(&self) -> &dyn filum_core::Bcsdf {
        self.loaded.bcsdf()
    }
}

#[pymethods]
impl Bcsdf {
    /// f(wi, wo) in 1/sr per channel: an (N, 3) float64 array.
    fn eval<'py>(
        &self,
        py: Python<'py>,
        wi: PyArrayLike2<'py, f64, AllowTypeChange>,
        wo: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (wi, wo) = (rows3(wi.as_array(), "wi")?, rows3(wo.as_array(), "wo")?);
        let f = py
            .detach(|| batch::eval(self.b(), &wi, &wo))
            .map_err(|e| to_py(py, e))?;
        Ok(array_n3(py, f))
    }

    /// The density (1/sr) with which `sample` draws wo given wi: an (N,) float64 array.
    fn pdf<'py>(
        &self,
        py: Python<'py>,
        wi: PyArrayLike2<'py, f64, AllowTypeChange>,
        wo: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (wi, wo) = (rows3(wi.as_array(), "wi")?, rows3(wo.as_array(), "wo")?);
        let p = py
            .detach(|| batch::pdf(self.b(), &wi, &wo))
            .map_err(|e| to_py(py, e))?;
        Ok(Array1::from(p).into_pyarray(py))
    }

    /// `eval` and `pdf` in one call: ((N, 3), (N,)).
    #[allow(clippy::type_complexity)]
    fn eval_pdf<'py>(
        &self,
        py: Python<'py>,
        wi: PyArrayLike2<'py, f64, AllowTypeChange>,
        wo: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>)> {
        let (wi, wo) = (rows3(wi.as_array(), "wi")?, rows3(wo.as_array(), "wo")?);
        let r = py
            .detach(|| batch::eval_pdf(self.b(), &wi, &wo))
            .map_err(|e| to_py(py, e))?;
        let p: Vec<f64> = r.iter().map(|x| x[3]).collect();
        let f = r.into_iter().map(|x| [x[0], x[1], x[2]]).collect();
        Ok((array_n3(py, f), Array1::from(p).into_pyarray(py)))
    }

    /// Draws one wo per row of wi from the uniform numbers u ((N, 3), each in [0, 1)).
    /// Returns (wo (N, 3), weight (N, 3) = f / pdf, pdf (N,)); rows from which nothing is
    /// scattered are zero.
    #[allow(clippy::type_complexity)]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        wi: PyArrayLike2<'py, f64, AllowTypeChange>,
        u: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let (wi, u) = (rows3(wi.as_array(), "wi")?, rows3(u.as_array(), "u")?);
        let s = py
            .detach(|| batch::sample(self.b(), &wi, &u))
            .map_err(|e| to_py(py, e))?;
        let wo = s.iter().map(|r| r.wo).collect();
        let w = s.iter().map(|r| r.weight).collect();
        let p: Vec<f64> = s.iter().map(|r| r.pdf).collect();
        Ok((
            array_n3(py, wo),
            array_n3(py, w),
            Array1::from(p).into_pyarray(py),
        ))
    }

    /// The directional albedo (the integral of f over wo) per channel: (N, 3).
    fn albedo<'py>(
        &self,
        py: Python<'py>,
        wi: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let wi = rows3(wi.as_array(), "wi")?;
        let a = py
            .detach(|| batch::albedo(self.b(), &wi))
            .map_err(|e| to_py(py, e))?;
        Ok(array_n3(py, a))
    }

    /// The cross-section's projected width along each azimuth (radians), relative to its
    /// reference diameter (1 for a circular fiber).
    fn projected_width<'py>(&self, py: Python<'py>, phi: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
        let w: Vec<f64> = phi.iter().map(|&p| self.b().projected_width(p)).collect();
        Array1::from(w).into_pyarray(py)
    }

    /// The largest projected width over all azimuths (the round proxy's diameter / D).
    #[getter]
    fn max_projected_width(&self) -> f64 {
        self.b().max_projected_width()
    }

    /// "table", "gmm", "analytic" or "gmm family".
    #[getter]
    fn kind(&self) -> &'static str {
        self.loaded.kind()
    }

    /// The file or folder it was read from.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// Whether `sample` draws directions exactly from `pdf`.
    #[getter]
    fn can_sample(&self) -> bool {
        self.b().flags().sampling
    }

    /// Bytes the representation holds in memory.
    #[getter]
    fn nbytes(&self) -> usize {
        self.loaded.bytes()
    }

    /// The metadata stored with a table or a model (its resolution, channels, fiber
    /// description, depth of shade, samples...) as a dict; None for analytic fibers and
    /// families.
    #[getter]
    fn meta<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let json = match &self.loaded {
            Loaded::Table(t) => serde_json::to_string(t.table().meta()),
            Loaded::Model(m) => serde_json::to_string(m.meta()),
            _ => return Ok(None),
        }
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(Some(py.import("json")?.call_method1("loads", (json,))?))
    }

    /// A table's values, shape (n_theta, n_phi, n_theta, n_phi, channels), float32 (a
    /// copy); a TypeError for other representations.
    fn values<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let Loaded::Table(t) = &self.loaded else {
            return Err(PyTypeError::new_err(format!(
                "{}: a {}, not a table: only tables have values",
                self.path.display(),
                self.loaded.kind()
            )));
        };
        let table = t.table();
        let shape = table.meta().shape();
        let v = numpy::ndarray::ArrayD::from_shape_vec(shape.to_vec(), table.values().to_vec())
            .expect("a table's values fill its shape");
        Ok(v.into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!(
            "filum.Bcsdf({:?}, kind={:?})",
            self.path.display().to_string(),
            self.loaded.kind()
        )
    }
}

/// Opens a BCSDF file (a table, a model, an analytic fiber TOML, a family folder), told
/// apart by content. `sampler` ("cdf" or "alias") is how a table samples.
#[pyfunction]
#[pyo3(signature = (path, sampler = "cdf"))]
fn load(py: Python<'_>, path: PathBuf, sampler: &str) -> PyResult<Bcsdf> {
    let kind = match sampler {
        "cdf" => SamplerKind::Cdf,
        "alias" => SamplerKind::Alias,
        s => {
            return Err(filum_exception(
                py,
                "InputError",
                format!("sampler = {s:?}: must be \"cdf\" or \"alias\""),
            ))
        }
    };
    let loaded = py
        .detach(|| bcsdf_file::open(&path, kind))
        .map_err(|e| to_py(py, e))?;
    Ok(Bcsdf { loaded, path })
}

/// Runs `filum ARGS... --json` in this process and returns the report as JSON text. The
/// command runs on its own thread; this one waits without the GIL and checks for Ctrl-C
/// every 50 ms: an interrupt asks the command to stop (nothing half-written is left, as with
/// the binary) and is raised as KeyboardInterrupt once it has.
#[pyfunction]
fn run(py: Python<'_>, args: Vec<String>) -> PyResult<String> {
    filum_core::interrupt::clear();
    let worker = std::thread::Builder::new()
        .name("filum".into())
        .spawn(move || filum_cli::run_json(&args).map(|v| v.to_string()))
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start a thread: {e}")))?;
    let mut interrupted = None;
    while !worker.is_finished() {
        py.detach(|| std::thread::sleep(Duration::from_millis(50)));
        if interrupted.is_none() {
            if let Err(e) = py.check_signals() {
                filum_core::interrupt::request(2);
                interrupted = Some(e);
            }
        }
    }
    let result = worker
        .join()
        .map_err(|_| PyRuntimeError::new_err("filum panicked: this is a bug, please report it"));
    filum_core::interrupt::clear();
    if let Some(e) = interrupted {
        return Err(e);
    }
    match result? {
        Ok(json) => Ok(json),
        Err(filum_cli::RunError::Failed(e)) => Err(to_py(py, e)),
        Err(e @ filum_cli::RunError::Usage { .. }) => {
            Err(filum_exception(py, "InputError", e.to_string()))
        }
        Err(e @ filum_cli::RunError::NoReport(_)) => Err(PyRuntimeError::new_err(e.to_string())),
    }
}

/// The long help of a command (`["dos", "study"]`), as `filum CMD --help` prints it.
#[pyfunction]
fn help(path: Vec<String>) -> Option<String> {
    filum_cli::help(&path.iter().map(String::as_str).collect::<Vec<_>>())
}

/// The subcommands under `path` (`[]` for the top level).
#[pyfunction]
fn subcommands(path: Vec<String>) -> Option<Vec<String>> {
    filum_cli::subcommands(&path.iter().map(String::as_str).collect::<Vec<_>>())
}

/// The arguments of a command: (keyword, flag, takes_value, repeated) per argument,
/// positional ones first (their flag is "").
#[pyfunction]
fn options(path: Vec<String>) -> Option<Vec<(String, String, bool, bool)>> {
    filum_cli::options(&path.iter().map(String::as_str).collect::<Vec<_>>()).map(|v| {
        v.into_iter()
            .map(|o| (o.name, o.flag, o.takes_value, o.repeated))
            .collect()
    })
}

/// filum's version.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn _filum(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Bcsdf>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(help, m)?)?;
    m.add_function(wrap_pyfunction!(subcommands, m)?)?;
    m.add_function(wrap_pyfunction!(options, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
