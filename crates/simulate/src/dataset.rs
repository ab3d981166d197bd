//! Reference tables: a set of simulated tables, each traced to a target noise, with a
//! manifest that says what each file is and how to check it (`filum dataset make`).
//!
//! An entry is a (fiber, DoS, seed). Two seeds of the same fiber and DoS are independent
//! simulations: the second is the yardstick of anything fitted to the first (fitting a table's
//! noise is not accuracy; `filum dataset study`). Each table goes to its own file as soon as it
//! is done and the manifest is rewritten after it, so an interrupted run loses only the table
//! in progress, and running the same command again skips the entries already on disk (their
//! size and sha256 match the manifest). Tables are too big for version control; the manifest
//! and the command are what a project keeps.

use crate::fiber::Fiber;
use crate::job::{Cells, Hooks, Job, TraceSpec};
use crate::sampler::Sampler;
use filum_core::{file, output, Error, Result};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::{Path, PathBuf};

/// The file that describes a dataset's folder.
pub const MANIFEST: &str = "manifest.json";

/// A set of reference tables to make.
#[derive(Debug, Clone)]
pub struct DatasetJob {
    /// The fibers.
    pub fibers: Vec<Fiber>,
    /// Depths of shade, % owf (every fiber at each).
    pub dos: Vec<f64>,
    /// Seeds (every fiber and DoS with each: two seeds give independent tables).
    pub seeds: Vec<u64>,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// The split-half noise every table is traced to.
    pub target_noise: f64,
    /// Paths per incoming cell of each table's first round.
    pub samples: u64,
    /// Per table: stop before a round that would end later than this.
    pub max_seconds: Option<f64>,
    /// Exploit the fibers' exact symmetries.
    pub symmetry: bool,
    /// The folder written.
    pub output: PathBuf,
    /// The program and build that traces, recorded for every table it makes (the CLI's is
    /// `filum 0.1.0 (git COMMIT)`): the same build makes the same bytes from the same
    /// settings and seeds.
    pub made_by: String,
}

/// One table of a dataset.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct DatasetEntry {
    /// File name, relative to the folder.
    pub file: String,
    /// The fiber's name.
    pub fiber: String,
    /// Depth of shade, % owf.
    pub dos: f64,
    /// Seed.
    pub seed: u64,
    /// The table's split-half noise.
    pub split_half_nrmse: f64,
    /// Whether it reached the target (else the time cap stopped it).
    pub reached: bool,
    /// Paths per incoming cell.
    pub samples_per_cell: u64,
    /// Paths traced.
    pub paths: u64,
    /// Seconds of its simulation.
    pub seconds: f64,
    /// Threads it ran on.
    pub threads: usize,
    /// Bytes of the file.
    pub bytes: u64,
    /// SHA-256 of the file, hex.
    pub sha256: String,
    /// How its exits reached the table (absent in manifests before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimator: Option<crate::goniometer::Estimator>,
    /// Whether each entry is the mean of its forward and reciprocal estimates (absent in
    /// manifests before reciprocity).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reciprocal: Option<bool>,
    /// The program and build that made it ([`DatasetJob::made_by`]; absent in manifests
    /// before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub made_by: Option<String>,
    /// The rounds it was traced in, each with its own and the mean's noise (absent in
    /// manifests before they were recorded): what a planner's choices cost, without the log.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rounds: Option<Vec<crate::rounds::Round>>,
}

/// What a dataset's folder holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DatasetManifest {
    /// Always `"filum dataset"`.
    pub kind: String,
    /// Cell size, degrees.
    pub res_deg: f64,
    /// The target noise.
    pub target_noise: f64,
    /// Whether the fibers' symmetries were exploited.
    pub symmetry: bool,
    /// The fibers, in full.
    pub fibers: Vec<Fiber>,
    /// The tables made so far.
    pub tables: Vec<DatasetEntry>,
}

impl DatasetManifest {
    /// Whether this dataset was made with these settings: the same cell size, target noise
    /// and symmetry, and the same description for every fiber named in both.
    pub fn made_like(
        &self,
        res_deg: f64,
        target_noise: f64,
        symmetry: bool,
        fibers: &[Fiber],
    ) -> bool {
        let same_fibers = fibers.iter().all(|f| {
            self.fibers.iter().all(|g| {
                g.name != f.name || serde_json::to_value(g).ok() == serde_json::to_value(f).ok()
            })
        });
        self.res_deg == res_deg
            && self.target_noise == target_noise
            && self.symmetry == symmetry
            && same_fibers
    }

    /// Whether `other` was made with this dataset's settings ([`DatasetManifest::made_like`]),
    /// so that the two can be studied as one.
    pub fn agrees_with(&self, other: &DatasetManifest) -> bool {
        self.made_like(
            other.res_deg,
            other.target_noise,
            other.symmetry,
            &other.fibers,
        )
    }
}

/// The file name of a (fiber, DoS, seed).
pub fn entry_file(fiber: &str, dos: f64, seed: u64) -> String {
    format!("{fiber}_dos{dos}_seed{seed}.filum")
}

/// SHA-256 of a file, hex.
pub fn sha256_file(path: &Path) -> Result<String> {
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf).map_err(|e| Error::io(path, e))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// Reads a dataset's manifest.
pub fn open_manifest(dir: &Path) -> Result<DatasetManifest> {
    let (path, text) =
        file::read_folder_manifest(dir, MANIFEST, "a dataset's", "filum dataset make -o DIR")?;
    parse_manifest(&path, &text)
}

/// Reads a manifest file, wherever it is (a committed copy included).
pub fn read_manifest(path: &Path) -> Result<DatasetManifest> {
    parse_manifest(path, &file::read_input(path, 64 << 20, "dataset manifest")?)
}

/// A manifest's text, checked.
fn parse_manifest(path: &Path, text: &[u8]) -> Result<DatasetManifest> {
    let m: DatasetManifest = serde_json::from_slice(text).map_err(|e| Error::bad_file(path, e))?;
    if m.kind != "filum dataset" {
        return Err(Error::bad_file(
            path,
            format!("kind {:?}: not a dataset manifest", m.kind),
        ));
    }
    Ok(m)
}

/// Checks a dataset's files against its manifest (size and sha256); returns the mismatches.
pub fn verify(dir: &Path, m: &DatasetManifest) -> Result<Vec<String>> {
    let mut bad = Vec::new();
    for e in &m.tables {
        let p = dir.join(&e.file);
        if !p.is_file() {
            bad.push(format!("{}: missing", e.file));
        } else if output::file_bytes(&p)? != e.bytes || sha256_file(&p)? != e.sha256 {
            bad.push(format!(
                "{}: differs from the manifest (size or sha256)",
                e.file
            ));
        }
    }
    Ok(bad)
}

/// How one table of a dataset's folder stands (`filum dataset verify`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TableCheck {
    /// File name, relative to the folder.
    pub file: String,
    /// Whether the file is there and has its manifest's size and sha256.
    pub intact: bool,
    /// Against the reference manifest: the same sha256, so the same bytes (`None` without a
    /// reference, or where the reference has no such table).
    pub identical: Option<bool>,
    /// The table's split-half noise, from its manifest.
    pub split_half_nrmse: f64,
    /// The reference's split-half noise of the same table.
    pub reference_split_half_nrmse: Option<f64>,
    /// The build that made it, from its manifest.
    pub made_by: Option<String>,
    /// The build that made the reference's.
    pub reference_made_by: Option<String>,
}

/// A dataset's folder checked against its manifest and, optionally, against a reference
/// manifest: the one a project commits, or another machine's (`filum dataset verify`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct DatasetVerification {
    /// The folder.
    pub dir: PathBuf,
    /// The reference manifest, if any.
    pub reference: Option<PathBuf>,
    /// Whether the reference was made with the folder's settings (grid, target noise,
    /// symmetry, fiber descriptions); tables of other settings cannot be identical.
    pub same_settings: Option<bool>,
    /// Every table of the folder's manifest.
    pub tables: Vec<TableCheck>,
    /// The reference's tables that the folder does not have.
    pub not_made: Vec<String>,
}

impl DatasetVerification {
    /// Every table intact and, against a reference, every one identical to it with none
    /// left to make.
    pub fn passed(&self) -> bool {
        self.problem().is_none()
    }

    /// Why the check fails, with a count, the worst first (`None` where it passes): tables
    /// damaged or missing, tables that differ from the reference's, the reference's tables
    /// not made, tables the reference lacks.
    pub fn problem(&self) -> Option<String> {
        let count = |f: &dyn Fn(&TableCheck) -> bool| self.tables.iter().filter(|t| f(t)).count();
        let damaged = count(&|t| !t.intact);
        let differ = count(&|t| t.identical == Some(false));
        let extra = count(&|t| t.identical.is_none());
        if damaged > 0 {
            Some(format!(
                "{damaged} tables missing or damaged (running the same dataset job again remakes them)"
            ))
        } else if differ > 0 {
            Some(format!("{differ} tables differ from the reference's"))
        } else if self.reference.is_none() {
            None
        } else if !self.not_made.is_empty() {
            Some(format!(
                "{} of the reference's tables are not made here",
                self.not_made.len()
            ))
        } else if extra > 0 {
            Some(format!("{extra} tables are not in the reference"))
        } else {
            None
        }
    }
}

/// Checks a dataset's folder against its manifest and, with `reference`, each table's sha256
/// against the reference manifest's entry of the same file: whether the command that made
/// the reference made the same bytes here.
pub fn verify_against(dir: &Path, reference: Option<&Path>) -> Result<DatasetVerification> {
    let m = open_manifest(dir)?;
    let bad = verify(dir, &m)?;
    let r = reference.map(read_manifest).transpose()?;
    let find = |file: &str| {
        r.as_ref()
            .and_then(|r| r.tables.iter().find(|e| e.file == file))
    };
    let tables = m
        .tables
        .iter()
        .map(|e| {
            let theirs = find(&e.file);
            TableCheck {
                file: e.file.clone(),
                intact: !bad.iter().any(|b| b.starts_with(&format!("{}:", e.file))),
                identical: theirs.map(|t| t.sha256 == e.sha256 && t.bytes == e.bytes),
                split_half_nrmse: e.split_half_nrmse,
                reference_split_half_nrmse: theirs.map(|t| t.split_half_nrmse),
                made_by: e.made_by.clone(),
                reference_made_by: theirs.and_then(|t| t.made_by.clone()),
            }
        })
        .collect();
    let not_made = r.as_ref().map_or(Vec::new(), |r| {
        r.tables
            .iter()
            .filter(|t| !m.tables.iter().any(|e| e.file == t.file))
            .map(|t| t.file.clone())
            .collect()
    });
    Ok(DatasetVerification {
        dir: dir.to_path_buf(),
        reference: reference.map(Path::to_path_buf),
        same_settings: r.as_ref().map(|r| m.agrees_with(r)),
        tables,
        not_made,
    })
}

/// What [`DatasetJob::run`] tells its caller: an entry begins (its index among all entries,
/// their count, its file), then the simulation's own hooks.
pub struct DatasetHooks<'a> {
    /// An entry begins (index, count, file name); `skipped` when it is already on disk.
    pub entry: &'a mut dyn FnMut(usize, usize, &str, bool),
    /// The simulation of the entry in progress.
    pub simulation: Hooks<'a>,
}

impl DatasetJob {
    /// Every (fiber, DoS, seed) of the job, in the order they are made.
    pub fn entries(&self) -> Vec<(usize, f64, u64)> {
        let mut v = Vec::new();
        for (f, _) in self.fibers.iter().enumerate() {
            for &d in &self.dos {
                for &s in &self.seeds {
                    v.push((f, d, s));
                }
            }
        }
        v
    }

    /// Every check that needs no tracing.
    pub fn check(&self) -> Result<()> {
        if self.fibers.is_empty() || self.dos.is_empty() || self.seeds.is_empty() {
            return Err(Error::input(
                "fibers, dos, seeds: a dataset needs at least one of each",
            ));
        }
        if self.output.is_file() {
            return Err(Error::input(format!(
                "output = {}: is a file; a dataset is a folder",
                self.output.display()
            )));
        }
        // A folder not yet made is made by `run` where its parent can take it.
        let probe_dir = if self.output.is_dir() {
            self.output.clone()
        } else {
            output::check_file("output", &self.output)?;
            match self.output.parent() {
                Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                _ => PathBuf::from("."),
            }
        };
        let mut seen = std::collections::BTreeSet::new();
        for (f, d, s) in self.entries() {
            let name = entry_file(&self.fibers[f].name, d, s);
            if !seen.insert(name.clone()) {
                return Err(Error::input(format!(
                    "fibers, dos, seeds: {name} is asked for twice"
                )));
            }
            let mut job = self.table_job(f, d, s);
            job.output = probe_dir.join(&name);
            job.check()?;
        }
        Ok(())
    }

    fn table_job(&self, f: usize, dos: f64, seed: u64) -> Job {
        Job {
            trace: TraceSpec {
                fiber: self.fibers[f].clone(),
                res_deg: self.res_deg,
                samples: self.samples,
                seed,
                cells: Cells::All,
                symmetry: self.symmetry,
                estimator: None,
                reciprocity: None,
                sampler: Sampler::default(),
            },
            dos,
            target_noise: Some(self.target_noise),
            max_seconds: self.max_seconds,
            output: self
                .output
                .join(entry_file(&self.fibers[f].name, dos, seed)),
        }
    }

    /// The manifest already in the folder, if it is this job's (same grid, target, symmetry
    /// and fibers): its entries whose files still match, and the fibers to describe (its
    /// own and this job's).
    fn resume(&self) -> Result<(Vec<DatasetEntry>, Vec<Fiber>)> {
        if !self.output.join(MANIFEST).exists() {
            return Ok((Vec::new(), self.fibers.clone()));
        }
        let m = open_manifest(&self.output)?;
        if !m.made_like(self.res_deg, self.target_noise, self.symmetry, &self.fibers) {
            return Err(Error::input(format!(
                "output = {}: holds a dataset of other settings (res, target noise, symmetry or \
                 fibers); choose another folder or remove it",
                self.output.display()
            )));
        }
        let bad = verify(&self.output, &m)?;
        // The fibers of the tables kept, with this run's: a folder filled by several runs
        // (other fibers, DoS or seeds) describes every fiber it holds.
        let mut fibers = m.fibers;
        for f in &self.fibers {
            if !fibers.iter().any(|g| g.name == f.name) {
                fibers.push(f.clone());
            }
        }
        let kept = m
            .tables
            .into_iter()
            .filter(|e| !bad.iter().any(|b| b.starts_with(&format!("{}:", e.file))))
            .collect();
        Ok((kept, fibers))
    }

    fn write_manifest(&self, tables: &[DatasetEntry], fibers: &[Fiber]) -> Result<DatasetManifest> {
        let m = DatasetManifest {
            kind: "filum dataset".into(),
            res_deg: self.res_deg,
            target_noise: self.target_noise,
            symmetry: self.symmetry,
            fibers: fibers.to_vec(),
            tables: tables.to_vec(),
        };
        let json = serde_json::to_vec_pretty(&m).expect("a manifest serialises");
        file::atomic_write(&self.output.join(MANIFEST), |w| {
            std::io::Write::write_all(w, &json)
        })?;
        Ok(m)
    }

    /// Memory the largest of its tables' runs holds ([`Job::memory_bytes`]).
    pub fn memory_bytes(&self) -> Result<u128> {
        let mut most = 0;
        for (f, d, s) in self.entries() {
            most = most.max(self.table_job(f, d, s).memory_bytes()?);
        }
        Ok(most)
    }

    /// Makes every table not yet on disk, rewriting the manifest after each.
    pub fn run(&self, hooks: DatasetHooks) -> Result<DatasetManifest> {
        self.check()?;
        output::check_memory(
            self.memory_bytes()?,
            &format!("a {} degree table", self.res_deg),
            "use a coarser `res`",
        )?;
        std::fs::create_dir_all(&self.output).map_err(|e| Error::io(&self.output, e))?;
        let (mut done, fibers) = self.resume()?;
        let entries = self.entries();
        let start = hooks.simulation.start;
        let (paths, cancel) = (hooks.simulation.paths, hooks.simulation.cancel);
        for (i, &(f, d, s)) in entries.iter().enumerate() {
            let name = entry_file(&self.fibers[f].name, d, s);
            let have = done.iter().any(|e| e.file == name);
            (hooks.entry)(i, entries.len(), &name, have);
            if have {
                continue;
            }
            let job = self.table_job(f, d, s);
            let r = job.run(Hooks {
                start: &mut *start,
                paths,
                cancel,
            })?;
            done.push(DatasetEntry {
                file: name.clone(),
                fiber: r.fiber,
                dos: d,
                seed: s,
                split_half_nrmse: r.simulation.split_half_nrmse,
                reached: r.reached.unwrap_or(false),
                samples_per_cell: r.samples.unwrap_or(self.samples),
                paths: r.simulation.paths,
                seconds: r.simulation.seconds,
                threads: r.threads,
                bytes: r.bytes,
                sha256: sha256_file(&job.output)?,
                estimator: Some(r.traced.estimator),
                reciprocal: Some(r.traced.reciprocal),
                made_by: Some(self.made_by.clone()),
                rounds: r.rounds,
            });
            self.write_manifest(&done, &fibers)?;
        }
        // The manifest lists the entries in the job's order whatever order they were made in.
        done.sort_by_key(|e| {
            entries
                .iter()
                .position(|&(f, d, s)| entry_file(&self.fibers[f].name, d, s) == e.file)
                .unwrap_or(usize::MAX)
        });
        self.write_manifest(&done, &fibers)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job(dir: &Path) -> DatasetJob {
        DatasetJob {
            fibers: vec![crate::fiber::load("polyester").unwrap()],
            dos: vec![0.0, 1.0],
            seeds: vec![1, 2],
            res_deg: 30.0,
            target_noise: 0.2,
            samples: 200,
            max_seconds: None,
            symmetry: true,
            output: dir.to_path_buf(),
            made_by: "filum test".into(),
        }
    }

    fn quiet_hooks<'a>(
        start: &'a mut dyn FnMut(&str, u64),
        entry: &'a mut dyn FnMut(usize, usize, &str, bool),
    ) -> DatasetHooks<'a> {
        DatasetHooks {
            entry,
            simulation: Hooks {
                start,
                paths: &|_| {},
                cancel: None,
            },
        }
    }

    #[test]
    fn a_dataset_reaches_its_target_and_resumes_without_retracing() {
        let dir = tempfile::tempdir().unwrap();
        let j = job(dir.path());
        let (mut start, mut entry) = (
            |_: &str, _: u64| {},
            |_: usize, _: usize, _: &str, _: bool| {},
        );
        let m = j.run(quiet_hooks(&mut start, &mut entry)).unwrap();
        assert_eq!(m.tables.len(), 4);
        for e in &m.tables {
            assert!(e.reached && e.split_half_nrmse <= 0.2, "{e:?}");
            let t = file::open_table_checked(&dir.path().join(&e.file)).unwrap();
            assert_eq!(t.meta().depth_of_shade, Some(e.dos));
            assert_eq!(t.meta().seed, Some(e.seed));
            // The rounds add up to the entry, the last one's mean is the table's noise.
            let rounds = e.rounds.as_ref().expect("a dataset records its rounds");
            let last = rounds.last().unwrap();
            assert_eq!(last.split_half_nrmse, e.split_half_nrmse);
            assert_eq!(last.total_samples, e.samples_per_cell);
            assert_eq!(rounds.iter().map(|r| r.paths).sum::<u64>(), e.paths);
        }
        // Two seeds are independent simulations: their tables differ.
        assert_ne!(m.tables[0].sha256, m.tables[1].sha256);
        assert!(verify(dir.path(), &m).unwrap().is_empty());
        // Again: every entry is skipped, the manifest is the same.
        let mut skipped = 0;
        let mut entry = |_: usize, _: usize, _: &str, s: bool| skipped += s as usize;
        let again = j.run(quiet_hooks(&mut start, &mut entry)).unwrap();
        assert_eq!(skipped, 4);
        assert_eq!(again.tables, m.tables);
        // A damaged file is found by its hash and made again.
        let victim = dir.path().join(&m.tables[2].file);
        let mut bytes = std::fs::read(&victim).unwrap();
        let n = bytes.len();
        bytes[n / 2] ^= 1;
        std::fs::write(&victim, bytes).unwrap();
        assert_eq!(verify(dir.path(), &m).unwrap().len(), 1);
        let mut skipped = 0;
        let mut entry = |_: usize, _: usize, _: &str, s: bool| skipped += s as usize;
        let fixed = j.run(quiet_hooks(&mut start, &mut entry)).unwrap();
        assert_eq!(skipped, 3);
        let hashes = |m: &DatasetManifest| {
            m.tables
                .iter()
                .map(|e| e.sha256.clone())
                .collect::<Vec<_>>()
        };
        assert_eq!(
            hashes(&fixed),
            hashes(&m),
            "the same seed makes the same table"
        );
    }

    #[test]
    fn every_committed_manifest_still_reads() {
        // The manifests docs/ keeps were written by older builds, without the fields added
        // since (estimator, reciprocal, made_by, rounds): they must stay readable, or
        // `filum dataset verify --against` would refuse the project's own records.
        let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/datasets");
        let mut read = 0;
        for f in std::fs::read_dir(&docs).unwrap() {
            let p = f.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if name.starts_with("manifest_") && name.ends_with(".json") {
                let m = read_manifest(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
                assert!(!m.tables.is_empty(), "{name}");
                read += 1;
            }
        }
        assert!(read >= 5, "{read} manifests under {}", docs.display());
    }

    #[test]
    fn a_folder_is_verified_against_another_machines_manifest() {
        let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let (mut start, mut entry) = (
            |_: &str, _: u64| {},
            |_: usize, _: usize, _: &str, _: bool| {},
        );
        let mut ja = job(a.path());
        ja.dos = vec![0.0];
        let ma = ja.run(quiet_hooks(&mut start, &mut entry)).unwrap();
        assert!(ma
            .tables
            .iter()
            .all(|e| e.made_by.as_deref() == Some("filum test")));
        // The reference: the same command made both of its seeds; this folder has one.
        let mut jb = job(b.path());
        (jb.dos, jb.seeds) = (vec![0.0], vec![1]);
        jb.run(quiet_hooks(&mut start, &mut entry)).unwrap();
        let reference = a.path().join(MANIFEST);
        let v = verify_against(b.path(), Some(&reference)).unwrap();
        assert_eq!(v.same_settings, Some(true));
        assert_eq!(v.tables.len(), 1);
        let t = &v.tables[0];
        assert!(t.intact && t.identical == Some(true), "{t:?}");
        assert_eq!(t.reference_split_half_nrmse, Some(t.split_half_nrmse));
        assert_eq!(v.not_made, vec![entry_file("polyester", 0.0, 2)]);
        assert!(!v.passed(), "a table of the reference is not made");
        assert!(verify_against(a.path(), Some(&reference)).unwrap().passed());
        // Without a reference only the folder's own manifest is checked.
        let own = verify_against(b.path(), None).unwrap();
        assert!(own.passed() && own.tables[0].identical.is_none());
        // Another seed under the reference's name differs; a damaged file is not intact.
        let mut m = open_manifest(b.path()).unwrap();
        m.tables[0].sha256 = ma.tables[1].sha256.clone();
        std::fs::write(b.path().join("other.json"), serde_json::to_vec(&m).unwrap()).unwrap();
        let v = verify_against(a.path(), Some(&b.path().join("other.json"))).unwrap();
        assert_eq!(v.tables[0].identical, Some(false));
        assert!(!v.passed());
        let victim = b.path().join(&m.tables[0].file);
        let mut bytes = std::fs::read(&victim).unwrap();
        bytes[100] ^= 1;
        std::fs::write(&victim, bytes).unwrap();
        let v = verify_against(b.path(), None).unwrap();
        assert!(!v.tables[0].intact && !v.passed());
        // A reference that is no manifest is refused, naming the file.
        let e = verify_against(b.path(), Some(&victim))
            .unwrap_err()
            .to_string();
        assert!(e.contains(&m.tables[0].file), "{e}");
    }

    #[test]
    fn a_folder_filled_by_two_runs_describes_both_fibers() {
        let dir = tempfile::tempdir().unwrap();
        let (mut start, mut entry) = (
            |_: &str, _: u64| {},
            |_: usize, _: usize, _: &str, _: bool| {},
        );
        let mut j = job(dir.path());
        (j.dos, j.seeds) = (vec![0.0], vec![1]);
        j.run(quiet_hooks(&mut start, &mut entry)).unwrap();
        j.fibers = vec![crate::fiber::load("silk").unwrap()];
        let m = j.run(quiet_hooks(&mut start, &mut entry)).unwrap();
        // This run's entries first, then those it kept.
        let names = |v: Vec<&String>| {
            let mut v: Vec<String> = v.into_iter().cloned().collect();
            v.sort();
            v
        };
        assert_eq!(
            names(m.tables.iter().map(|e| &e.fiber).collect()),
            ["polyester", "silk"]
        );
        assert_eq!(
            names(m.fibers.iter().map(|f| &f.name).collect()),
            ["polyester", "silk"]
        );
        assert!(verify(dir.path(), &m).unwrap().is_empty());
    }

    #[test]
    fn a_folder_of_other_settings_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut j = job(dir.path());
        j.dos = vec![0.0];
        j.seeds = vec![1];
        let (mut start, mut entry) = (
            |_: &str, _: u64| {},
            |_: usize, _: usize, _: &str, _: bool| {},
        );
        j.run(quiet_hooks(&mut start, &mut entry)).unwrap();
        j.target_noise = 0.1;
        let e = j
            .run(quiet_hooks(&mut start, &mut entry))
            .unwrap_err()
            .to_string();
        assert!(e.contains("other settings"), "{e}");
        j.seeds = vec![1, 1];
        let e = j.check().unwrap_err().to_string();
        assert!(e.contains("asked for twice"), "{e}");
    }
}
