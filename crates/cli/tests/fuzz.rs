//! Mutation fuzzing of every parser of untrusted input: table, shard and model files and fiber
//! descriptions. Each target starts from valid files that filum wrote, mutates them (bit
//! flips, interesting bytes, truncation, chunks repeated or removed, numbers in the JSON
//! trailer or the TOML replaced by extreme values) and asserts that the parser returns a value
//! or an error and never panics; what it accepts is then used (values read, a fiber built),
//! which must not panic either.
//!
//! Written by hand rather than with `cargo fuzz` because libFuzzer needs a nightly compiler,
//! and this way the same targets run on stable in CI for a short budget; each runs for
//! `FILUM_FUZZ_SECONDS` (default 2) with a fixed seed per target, so a failure reproduces.
//! Long runs: `FILUM_FUZZ_SECONDS=600 cargo test --release -p filum-cli --test fuzz`.

mod common;
use common::filum;
use rand::{RngExt, SeedableRng};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::time::{Duration, Instant};

fn budget() -> Duration {
    let s: f64 = std::env::var("FILUM_FUZZ_SECONDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2.0);
    Duration::from_secs_f64(s)
}

/// Values that break parsers: boundaries, NaN/Inf spellings, huge and negative numbers.
const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "1",
    "-1",
    "2",
    "3",
    "1e300",
    "-1e300",
    "1e-300",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "1e999",
    "18446744073709551615",
    "18446744073709551616",
    "-9223372036854775808",
    "4294967296",
    "0.5",
    "65537",
    "1e7",
    "\"x\"",
    "[]",
    "[1,2,3,4]",
    "null",
    "true",
    "{}",
];

/// One random mutation of `b`.
fn mutate(b: &mut Vec<u8>, rng: &mut rand_pcg::Pcg64Mcg) {
    if b.is_empty() {
        b.push(rng.random());
        return;
    }
    let n = b.len();
    match rng.random_range(0..8u32) {
        0 => {
            let i = rng.random_range(0..n);
            b[i] ^= 1 << rng.random_range(0..8u32);
        }
        1 => {
            let i = rng.random_range(0..n);
            b[i] = [0u8, 0xff, 0x7f, 0x80, b'9', b'-', b'"', b'{'][rng.random_range(0..8usize)];
        }
        2 => b.truncate(rng.random_range(0..n)),
        3 => {
            let i = rng.random_range(0..n);
            let l = rng.random_range(1..=(n - i).min(64));
            b.drain(i..i + l);
        }
        4 => {
            let i = rng.random_range(0..n);
            let l = rng.random_range(1..=(n - i).min(64));
            let chunk: Vec<u8> = b[i..i + l].to_vec();
            let at = rng.random_range(0..=b.len());
            b.splice(at..at, chunk);
        }
        5 => {
            // Overwrite 4 or 8 bytes with an extreme integer (lengths, versions, shapes).
            let v: u64 = [0, 1, u32::MAX as u64, u64::MAX, 1 << 40, 7][rng.random_range(0..6usize)];
            let w = if rng.random::<bool>() { 4 } else { 8 };
            if n >= w {
                let i = rng.random_range(0..=n - w);
                b[i..i + w].copy_from_slice(&v.to_le_bytes()[..w]);
            }
        }
        _ => replace_number(b, rng),
    }
}

/// Replaces one number of the text parts of `b` (a JSON trailer, a TOML file) by an extreme
/// value, keeping the rest: structure-aware, so that the parser's checks beyond the syntax are
/// reached.
fn replace_number(b: &mut Vec<u8>, rng: &mut rand_pcg::Pcg64Mcg) {
    let starts: Vec<usize> = (0..b.len())
        .filter(|&i| b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_alphanumeric()))
        .collect();
    if starts.is_empty() {
        return;
    }
    let i = starts[rng.random_range(0..starts.len())];
    let mut j = i;
    while j < b.len() && (b[j].is_ascii_digit() || b".eE+-".contains(&b[j])) {
        j += 1;
    }
    let v = NUMBERS[rng.random_range(0..NUMBERS.len())];
    b.splice(i..j, v.bytes());
}

/// Runs `target` on mutants of `seeds` for the budget; returns how many it tried.
fn fuzz(name: &str, seed: u64, seeds: &[Vec<u8>], mut target: impl FnMut(&[u8])) -> u64 {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let (start, budget) = (Instant::now(), budget());
    let mut cases = 0u64;
    while start.elapsed() < budget {
        let mut b = seeds[rng.random_range(0..seeds.len())].clone();
        for _ in 0..rng.random_range(1..4u32) {
            mutate(&mut b, &mut rng);
        }
        let r = catch_unwind(AssertUnwindSafe(|| target(&b)));
        if r.is_err() {
            let keep = std::env::temp_dir().join(format!("filum-fuzz-{name}-{cases}.bin"));
            std::fs::write(&keep, &b).unwrap();
            panic!(
                "{name}: case {cases} panicked; its input is in {}",
                keep.display()
            );
        }
        cases += 1;
    }
    eprintln!(
        "{name}: {cases} mutants in {:.0} s, no panic",
        start.elapsed().as_secs_f64()
    );
    cases
}

fn run(args: &[&str]) {
    let out = filum(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn write(dir: &Path, b: &[u8]) -> std::path::PathBuf {
    let p = dir.join("case");
    std::fs::write(&p, b).unwrap();
    p
}

#[test]
fn table_and_shard_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = |n: &str| d.join(n).to_str().unwrap().to_string();
    run(&["tabulate", "--res", "45", "-o", &s("t.filum")]);
    run(&[
        "simulate",
        "--fiber",
        "polyester",
        "--res",
        "45",
        "--samples",
        "20",
        "--cells",
        "0..8",
        "-o",
        &s("p.shard"),
    ]);
    let seeds = vec![
        std::fs::read(s("t.filum")).unwrap(),
        std::fs::read(s("p.shard")).unwrap(),
    ];
    let work = tempfile::tempdir().unwrap();
    let n = fuzz("table", 11, &seeds, |b| {
        let p = write(work.path(), b);
        if let Ok(t) = filum_core::file::open_table(&p) {
            // What is accepted is usable: the values are all there and the grid holds.
            let g = t.grid();
            assert_eq!(t.values().len(), g.cells() * g.cells() * t.channels());
            let _ = filum_core::check::albedo_mean_per_cell(&t);
        }
    });
    assert!(n > 0);
    let n = fuzz("shard", 12, &seeds, |b| {
        let p = write(work.path(), b);
        if let Ok((shard, part)) = filum_simulate::shard::read_shard(&p) {
            let meta = shard.table;
            let g = meta
                .validate()
                .expect("an accepted shard has valid metadata");
            assert_eq!(
                part.values.len(),
                part.cells.len() * g.cells() * meta.channels
            );
        }
    });
    assert!(n > 0);
}

#[test]
fn model_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = |n: &str| d.join(n).to_str().unwrap().to_string();
    run(&["tabulate", "--res", "45", "-o", &s("t.filum")]);
    run(&["fit", &s("t.filum"), "-k", "2", "-o", &s("m.gmm")]);
    let seeds = vec![std::fs::read(s("m.gmm")).unwrap()];
    let work = tempfile::tempdir().unwrap();
    let n = fuzz("model", 13, &seeds, |b| {
        let p = write(work.path(), b);
        if let Ok(m) = filum_compress::file::read_model(&p) {
            // An accepted model evaluates to finite values.
            use filum_core::Bcsdf;
            let wi = filum_core::Dir::from_degrees(60.0, 10.0);
            let wo = filum_core::Dir::from_degrees(120.0, 200.0);
            let f = m.eval(wi, wo);
            assert!(f.0.iter().all(|v| v.is_finite()), "{f:?}");
        }
    });
    assert!(n > 0);
}

#[test]
fn fiber_descriptions() {
    let seeds: Vec<Vec<u8>> = filum_simulate::fiber::PRESETS
        .iter()
        .map(|(name, _)| {
            filum_simulate::fiber::preset_source(name)
                .unwrap()
                .as_bytes()
                .to_vec()
        })
        .collect();
    let n = fuzz("fiber", 14, &seeds, |b| {
        let Ok(text) = std::str::from_utf8(b) else {
            return;
        };
        if let Ok(f) = filum_simulate::fiber::Fiber::from_toml(text, "fuzz.toml") {
            // An accepted description builds (or is refused) quickly, and round-trips.
            let t = Instant::now();
            if let Ok((cs, optics)) = f.build(1.0) {
                assert!(optics.eta > 1.0 && optics.sigma_a.iter().all(|s| s.is_finite()));
                let _ = cs.extent([1.0, 0.0]);
            }
            assert!(t.elapsed() < Duration::from_secs(5), "slow build: {text}");
            let back = filum_simulate::fiber::Fiber::from_toml(&f.to_toml(), "again.toml");
            assert!(back.is_ok(), "does not round-trip: {text}");
        }
    });
    assert!(n > 0);
}
