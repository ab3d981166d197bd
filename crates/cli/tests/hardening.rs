//! Regression tests of the hardening classes: no input is overwritten by an output, file
//! names that are not UTF-8 and unusable standard output give exit 2 with one line, never a
//! panic.

mod common;
use common::{cmd, expect_input_error, filum, interrupt, json};
use std::process::{Command, Stdio};

fn table(dir: &std::path::Path) -> String {
    let t = dir.join("t.filum");
    assert!(
        filum(&["tabulate", "--res", "30", "-o", t.to_str().unwrap()])
            .status
            .success()
    );
    t.to_str().unwrap().to_string()
}

#[test]
fn an_output_never_overwrites_an_input() {
    let dir = tempfile::tempdir().unwrap();
    let t = table(dir.path());
    let before = std::fs::read(&t).unwrap();
    let m = dir.path().join("m.gmm");
    let m = m.to_str().unwrap();
    assert!(filum(&["fit", &t, "-k", "2", "-o", m]).status.success());
    let model_before = std::fs::read(m).unwrap();
    // A model named like an image (files are told apart by content, not name).
    let png = dir.path().join("model.png");
    std::fs::copy(m, &png).unwrap();
    let png = png.to_str().unwrap();
    // The same path, and the same file by another spelling.
    let other_spelling = format!("{}/./t.filum", dir.path().display());
    for args in [
        vec!["fit", &t, "-k", "2", "-o", &t],
        vec!["fit", &t, "-k", "2", "-o", &other_spelling],
        vec!["fit", &t, "-k", "2", "-o", m, "--export-json", m],
        vec!["sample", &t, "--theta-i", "45", "-n", "10", "-o", &t],
        vec!["slice", &t, "--theta-i", "45", "-o", &t],
        vec!["sh", &t, "--plot", &t],
        vec!["export", m, "-o", m],
        vec!["merge", &t, "-o", &t],
        vec![
            "render",
            "--scene",
            "one-fiber",
            "--bcsdf",
            png,
            "--spp",
            "1",
            "-o",
            png,
        ],
    ] {
        let out = filum(&args);
        expect_input_error(&out, "choose");
        assert_eq!(
            std::fs::read(&t).unwrap(),
            before,
            "{args:?} changed the table"
        );
        assert_eq!(
            std::fs::read(m).unwrap(),
            model_before,
            "{args:?} changed the model"
        );
        assert_eq!(
            std::fs::read(png).unwrap(),
            model_before,
            "{args:?} changed the model"
        );
    }
}

#[test]
fn a_file_name_that_is_not_utf8_is_refused_before_any_work() {
    use std::os::unix::ffi::OsStrExt;
    let dir = tempfile::tempdir().unwrap();
    let t = table(dir.path());
    let bad = dir.path().join(std::ffi::OsStr::from_bytes(b"a\xff.filum"));
    std::fs::copy(&t, &bad).unwrap();
    for cmd in [vec!["info"], vec!["check"], vec!["sh"]] {
        let out = Command::new(env!("CARGO_BIN_EXE_filum"))
            .args(&cmd)
            .arg(&bad)
            .output()
            .unwrap();
        expect_input_error(&out, "not valid UTF-8");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_filum"))
        .args(["fit", &t, "-k", "2", "-o"])
        .arg(dir.path().join(std::ffi::OsStr::from_bytes(b"m\xfe.gmm")))
        .output()
        .unwrap();
    expect_input_error(&out, "not valid UTF-8");
    assert!(!std::fs::read_dir(dir.path()).unwrap().any(|e| e
        .unwrap()
        .file_name()
        .as_bytes()
        .starts_with(b"m")));
}

#[test]
fn unusable_standard_output_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let t = table(dir.path());
    // A full device.
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_filum"))
        .args(["info", &t])
        .stdout(Stdio::from(full))
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("standard output") && !err.contains("panicked"),
        "{err}"
    );
    // A pipe closed by the reader (`filum fibers | head -1`): the reader wants no more, so
    // filum stops quietly and succeeds. What it printed first is the first line.
    let mut child = Command::new(env!("CARGO_BIN_EXE_filum"))
        .args(["fibers", "cotton", "--toml"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && err.is_empty(),
        "{:?} {err}",
        out.status
    );
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "'{}' fibers | head -n 1",
            env!("CARGO_BIN_EXE_filum")
        ))
        .output()
        .unwrap();
    let (text, err) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(
        text.starts_with("cotton") && err.is_empty(),
        "{text} / {err}"
    );
}

#[test]
fn work_that_cannot_fit_in_memory_is_refused_before_it_starts() {
    let dir = tempfile::tempdir().unwrap();
    let t = table(dir.path());
    let o = dir.path().join("x");
    let o = o.to_str().unwrap();
    let start = std::time::Instant::now();
    expect_input_error(
        &filum(&[
            "sample",
            &t,
            "--theta-i",
            "45",
            "-n",
            "18446744073709551615",
            "-o",
            o,
        ]),
        "-n",
    );
    expect_input_error(
        &cmd("simulate --fiber polyester --res 1 --samples 2 -o")
            .arg(o)
            .run(),
        "use a coarser --res, or split the work into shards (--shard)",
    );
    // The libraries' own memory checks, retold with each command's flags.
    let record = [
        "simulate",
        "--fiber",
        "polyester",
        "--res",
        "1",
        "--recolourable",
        "-o",
        o,
    ];
    expect_input_error(&filum(&record), "fewer --length-bins, or split");
    let sweep = [
        "dos",
        "sweep",
        "--fiber",
        "polyester",
        "--res",
        "0.5",
        "-o",
        o,
    ];
    // (A circle: its traced cells are counted at once, not by a search over its 4 n_phi maps,
    // which took 20 s here.)
    let out = filum(&sweep);
    expect_input_error(&out, "needs about");
    expect_input_error(&out, "use a coarser --res");
    let dataset = [
        "dataset", "make", "--fibers", "cotton", "--res", "0.5", "-o", o,
    ];
    let out = filum(&dataset);
    expect_input_error(&out, "a 0.5 degree table needs about");
    expect_input_error(&out, "use a coarser --res");
    expect_input_error(&filum(&["tabulate", "--res", "0.5", "-o", o]), "--res");
    // Refused at once, not after allocating.
    assert!(start.elapsed().as_secs() < 20);
    assert!(!std::path::Path::new(o).exists());
}

#[test]
fn every_argument_is_checked_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let t = table(dir.path());
    let start = std::time::Instant::now();
    let d = dir.path().join("demo");
    expect_input_error(
        &filum(&["demo", "--res", "7", "--out", d.to_str().unwrap()]),
        "--res",
    );
    assert!(
        !d.exists(),
        "the demo folder was made before --res was checked"
    );
    expect_input_error(
        &filum(&["bench", "simulate", "--fiber", "kevlar"]),
        "kevlar",
    );
    let pics = dir.path().join("pics");
    expect_input_error(
        &filum(&[
            "compare",
            &t,
            &t,
            "--plot",
            pics.to_str().unwrap(),
            "--theta-i",
            "200",
        ]),
        "--theta-i",
    );
    assert!(
        !pics.exists(),
        "the picture folder was made before --theta-i was checked"
    );
    // None of them did the work first (the benchmark alone takes minutes).
    assert!(start.elapsed().as_secs() < 20);
}

#[test]
fn an_absurd_fiber_size_is_refused_not_simulated_into_zeros() {
    let dir = tempfile::tempdir().unwrap();
    let toml = String::from_utf8(filum(&["fibers", "polyester", "--toml"]).stdout).unwrap();
    let p = dir.path().join("huge.toml");
    std::fs::write(&p, toml.replace("diameter = 15.0", "diameter = 1e200")).unwrap();
    expect_input_error(
        &filum(&["fibers", p.to_str().unwrap()]),
        "cross_section.diameter = 1e200",
    );
}

#[cfg(unix)]
#[test]
fn interrupts_stop_long_commands_and_leave_nothing() {
    let simulate = [
        "simulate",
        "--fiber",
        "cotton",
        "--res",
        "10",
        "--samples",
        "2000000",
    ];
    // A 3-degree analytic table takes seconds: interrupted while tabulating, it finishes the
    // quadrature, then refuses to commit the write.
    let tabulate = ["tabulate", "--res", "3"];
    for (args, signal, code) in [
        (&simulate[..], "-INT", 130),
        (&simulate[..], "-TERM", 143),
        (&tabulate[..], "-TERM", 143),
    ] {
        let (got, err, left) = interrupt(args, signal, 700);
        assert_eq!(got, Some(code), "{args:?} {signal}: {err}");
        assert!(
            err.contains("interrupted") && !err.contains("panicked"),
            "{args:?}: {err}"
        );
        // Nothing under the output name, and no temporary left beside it.
        assert!(left.is_empty(), "{args:?} left {left:?}");
    }
}

#[test]
fn fiber_descriptions_that_would_be_silently_wrong_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let toml = String::from_utf8(filum(&["fibers", "polyester", "--toml"]).stdout).unwrap();
    assert!(toml.contains("eta = 1.6"), "{toml}");
    let try_fiber = |name: &str, text: String, needle: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        expect_input_error(&filum(&["fibers", p.to_str().unwrap()]), needle);
    };
    try_fiber(
        "four.toml",
        toml.replace(
            "sigma_a = [0.0, 0.0, 0.0]",
            "sigma_a = [0.0, 0.0, 0.0, 0.5]",
        ),
        "expected 3 numbers, got 4",
    );
    try_fiber(
        "both.toml",
        toml.replace("\neta = ", "\nbirefringence = [1.725, 1.537]\neta = "),
        "optics.eta and optics.birefringence: give one",
    );
    let polygon = |pts: &str| {
        format!(
            "name = \"p\"\n[cross_section]\nshape = \"polygon\"\npoints = {pts}\n[optics]\neta = 1.5\n"
        )
    };
    try_fiber(
        "3d.toml",
        polygon("[[0,0,0],[10,0,0],[0,10,0]]"),
        "point 0: expected 2 numbers, got 3",
    );
    try_fiber(
        "touch.toml",
        polygon("[[0,0],[10,0],[10,10],[5,0],[0,10]]"),
        "crosses or touches itself",
    );
    try_fiber(
        "far.toml",
        polygon("[[0,0],[1e300,0],[0,1e300]]"),
        "cross_section.points[1]",
    );
}

#[test]
fn an_edge_band_without_cells_reports_null_not_a_perfect_zero() {
    let dir = tempfile::tempdir().unwrap();
    let t = table(dir.path());
    let m = dir.path().join("m.gmm");
    let m = m.to_str().unwrap();
    assert!(filum(&["fit", &t, "-k", "2", "-o", m]).status.success());
    // 30-degree cells: the nearest centre is 15 degrees from the axis.
    let v = json(&filum(&["compare", &t, m, "--edge-deg", "2", "--json"]));
    assert!(v["edge_nrmse"].is_null(), "{v}");
    assert!(v["nrmse"].as_f64().unwrap() > 0.0);
    let out = filum(&["compare", &t, m, "--edge-deg", "2"]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("n/a"));
}

#[cfg(unix)]
#[test]
fn bad_paths_exit_2_and_devices_take_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let t = table(dir.path());
    // A loop of symbolic links is a bad path (exit 2), not a machine failure (1).
    let (a, b) = (dir.path().join("loop_a"), dir.path().join("loop_b"));
    std::os::unix::fs::symlink(&b, &a).unwrap();
    std::os::unix::fs::symlink(&a, &b).unwrap();
    expect_input_error(&filum(&["info", a.to_str().unwrap()]), "symbolic links");
    // A picture written to a device: the encoder gets a file of the right suffix, then the
    // bytes are copied.
    let out = filum(&["slice", &t, "--theta-i", "60", "-o", "/dev/null"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn messages_name_the_real_problem() {
    let dir = tempfile::tempdir().unwrap();
    let t = table(dir.path());
    // A misspelled metadata key (same length, so the file is otherwise intact) is refused by
    // name, not read as an absent value.
    let bytes = std::fs::read(&t).unwrap();
    let key = b"\"depth_of_shade\"";
    let at = bytes
        .windows(key.len())
        .position(|w| w == key)
        .expect("the key in the trailer");
    let mut bad = bytes.clone();
    bad[at..at + key.len()].copy_from_slice(b"\"depth_of_shadx\"");
    let p = dir.path().join("misspelled.filum");
    std::fs::write(&p, &bad).unwrap();
    expect_input_error(
        &filum(&["info", p.to_str().unwrap()]),
        "unknown field `depth_of_shadx`",
    );
    // A file that is only the start of a .npy header is truncated, not "not an array".
    let p = dir.path().join("seven.filum");
    std::fs::write(&p, b"\x93NUMPY\x01").unwrap();
    expect_input_error(&filum(&["info", p.to_str().unwrap()]), "truncated: 7 bytes");
    // A table cut short (a copy or a disk that ran out) is truncated wherever it is opened,
    // including as a BCSDF to render with (which once called it "a plain .npy array").
    let p = dir.path().join("cut.filum");
    std::fs::write(&p, &bytes[..1000]).unwrap();
    let cut = p.to_str().unwrap();
    let exr = dir.path().join("x.exr");
    let exr = exr.to_str().unwrap();
    let npy = dir.path().join("x.npy");
    let npy = npy.to_str().unwrap();
    for args in [
        vec!["info", cut],
        vec!["check", cut],
        vec![
            "render",
            "--scene",
            "cotton-patch",
            "--bcsdf",
            cut,
            "--size",
            "8x8",
            "--spp",
            "1",
            "-o",
            exr,
        ],
        vec!["eval", cut, cut, "-o", npy],
    ] {
        expect_input_error(&filum(&args), "truncated: the array of shape");
    }
    // Each count is blamed under its own flag, before any work.
    for (flag, needle) in [
        ("--speed-samples", "--speed-samples 0"),
        ("--noise-samples", "--noise-samples 0"),
    ] {
        expect_input_error(&filum(&["bench", "simulate", flag, "0"]), needle);
    }
    // slice says which value it shows, and gives the stored maxima per channel.
    let png = dir.path().join("s.png");
    for (channel, shown) in [("mean", "mean of the channels"), ("g", "G")] {
        let v = json(&filum(&[
            "slice",
            &t,
            "--theta-i",
            "45",
            "--channel",
            channel,
            "-o",
            png.to_str().unwrap(),
            "--json",
        ]));
        assert_eq!(v["channel"], shown, "{v}");
        let per: Vec<f64> = v["max_per_channel"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(per.len(), 3);
        let max = v["max"].as_f64().unwrap();
        if channel == "g" {
            assert_eq!(max, per[1]);
        } else {
            assert!(max <= per.iter().cloned().fold(0.0, f64::max) + 1e-12);
        }
    }
}

#[test]
fn a_damaged_length_near_2_64_is_refused_not_wrapped() {
    // Found by the model fuzz target: a metadata length close to 2^64 wrapped the bounds check
    // around and panicked on the slice.
    let dir = tempfile::tempdir().unwrap();
    let t = table(dir.path());
    let m = dir.path().join("m.gmm");
    assert!(filum(&["fit", &t, "-k", "2", "-o", m.to_str().unwrap()])
        .status
        .success());
    let mut b = std::fs::read(&m).unwrap();
    b[16..24].copy_from_slice(&(u64::MAX - 7).to_le_bytes());
    let bad = dir.path().join("wrapped.gmm");
    std::fs::write(&bad, &b).unwrap();
    expect_input_error(
        &filum(&["info", bad.to_str().unwrap()]),
        "truncated: metadata",
    );
}

#[test]
fn folder_study_and_fit_mistakes_are_refused_by_name_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    // A coarse table has fewer rows than the default 30 levels: `sh` takes all it resolves.
    let coarse = d("coarse.filum");
    assert!(filum(&["tabulate", "--res", "20", "-o", &coarse])
        .status
        .success());
    let v = json(&filum(&["sh", &coarse, "--json", "-q"]));
    assert_eq!(v["levels"].as_array().unwrap().len(), 9, "{v}");
    // A model or a folder where a table is read is told as what it is.
    let model = d("m.gmm");
    assert!(filum(&["fit", &coarse, "-k", "1", "-o", &model, "-q"])
        .status
        .success());
    expect_input_error(
        &filum(&["sh", &model]),
        "a Gaussian-mixture model, not a table",
    );
    // Among several tables, before the first spectrum.
    let out = filum(&["sh", &coarse, &model]);
    expect_input_error(&out, "a Gaussian-mixture model, not a table");
    assert!(out.stdout.is_empty(), "a spectrum was printed first");
    expect_input_error(
        &filum(&["info", dir.path().to_str().unwrap()]),
        "is a folder, not a filum file",
    );
    // Folders that a command writes as a whole: missing, or without their manifest.
    expect_input_error(
        &filum(&["dos", "study", &d("nothing")]),
        "does not exist: a sweep's folder",
    );
    expect_input_error(
        &filum(&["dataset", "study", dir.path().to_str().unwrap()]),
        "no manifest.json here, so not a dataset's folder",
    );
    // A sweep's range and count under their own flags, once each.
    let out = filum(&[
        "dos",
        "sweep",
        "--fiber",
        "polyester",
        "--count",
        "0",
        "-o",
        &d("s"),
    ]);
    expect_input_error(&out, "--count 0: a sweep needs at least its two ends");
    assert_eq!(
        String::from_utf8_lossy(&out.stderr)
            .matches("count")
            .count(),
        1
    );
    expect_input_error(
        &filum(&[
            "dos",
            "sweep",
            "--fiber",
            "polyester",
            "--dos-range",
            "0..2",
            "-o",
            &d("s"),
        ]),
        "--dos-range 0..2: geometric --spacing needs A > 0",
    );
    // Three DoS are all anchors: no DoS is left to measure, so no study (it printed a mean
    // of nothing, -0).
    let three = d("three");
    assert!(filum(&[
        "dos",
        "sweep",
        "--fiber",
        "polyester",
        "--count",
        "3",
        "--res",
        "30",
        "--samples",
        "20",
        "-q",
        "-o",
        &three,
    ])
    .status
    .success());
    expect_input_error(
        &filum(&["dos", "study", &three]),
        "a study needs at least 4 of each (three anchors and one to measure)",
    );
    // A family's anchors, each checked before the first fit.
    let rec = d("r.frec");
    assert!(
        cmd("simulate --fiber polyester --res 30 --samples 20 --recolourable -q -o")
            .arg(&rec)
            .run()
            .status
            .success()
    );
    for (anchors, says) in [
        ("1,-2", "--anchors[1] -2: a depth of shade"),
        ("0.5,2,0.5", "--anchors[2] 0.5: given twice"),
    ] {
        let out = filum(&["dos", "family", &rec, "--anchors", anchors, "-o", &d("fam")]);
        expect_input_error(&out, says);
        assert!(!dir.path().join("fam").exists());
    }
    // No EM iteration is no fit; a sweep's every option is checked before its first fit.
    expect_input_error(
        &filum(&["fit", &coarse, "--max-iter", "0", "-o", &d("x.gmm")]),
        "--max-iter 0: at least one EM iteration",
    );
    for (flag, value, says) in [
        ("--incoming-res", "20,7", "--incoming-res 7"),
        ("--joint", "0", "--joint 0: must be in 1..="),
    ] {
        let out = filum(&["fit", &coarse, "--sweep", "-k", "1,2", flag, value]);
        expect_input_error(&out, says);
        assert!(out.stdout.is_empty(), "a fit ran first");
    }
    // A benchmark's target noise is a split-half figure, below 1.
    expect_input_error(
        &filum(&["bench", "simulate", "--target", "2"]),
        "--target 2: need a split_half_nrmse in (0, 1)",
    );
}

#[test]
fn an_analytic_fiber_too_glossy_to_resolve_is_refused_not_rendered_as_glints() {
    // Its lobes would need 12 million offsets across the width; the most an analytic fiber
    // takes is 2^20, which would leave one glint per offset instead of the far field.
    let dir = tempfile::tempdir().unwrap();
    let an = dir.path().join("glossy.toml");
    std::fs::write(
        &an,
        "[chiang]\neta = 1.55\nbeta_m = 0.3\nbeta_n = 1e-6\nalpha_deg = 2.0\n",
    )
    .unwrap();
    let an = an.to_str().unwrap();
    let out = dir.path().join("r.exr");
    for args in [
        vec![
            "eval",
            an,
            an,
            "--query",
            "albedo",
            "-o",
            out.to_str().unwrap(),
        ],
        vec![
            "render",
            "--scene",
            "cotton-patch",
            "--bcsdf",
            an,
            "--spp",
            "1",
            "--size",
            "8x6",
            "-o",
            out.to_str().unwrap(),
        ],
    ] {
        expect_input_error(&filum(&args), "beta_n = 1e-6: azimuthal lobes this narrow");
    }
    assert!(!out.exists());
}
