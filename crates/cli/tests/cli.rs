//! End-to-end tests of the `filum` binary: JSON contracts, physics figures, and that bad
//! arguments and bad files give exit status 2 and a message, never a panic.

use std::path::{Path, PathBuf};
mod common;
use common::{expect_input_error, filum, json};

fn tabulate(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let p = dir.join(name);
    let mut args = vec![
        "tabulate", "--model", "chiang", "--res", "10", "--eta", "1.55",
    ];
    for (flag, default) in [("--beta-m", "0.3"), ("--beta-n", "0.3")] {
        if !extra.contains(&flag) {
            args.extend_from_slice(&[flag, default]);
        }
    }
    args.extend_from_slice(extra);
    args.extend_from_slice(&["-o", p.to_str().unwrap(), "--json"]);
    let v = json(&filum(&args));
    assert!(v["bytes"].as_u64().unwrap() > 0);
    p
}

#[test]
fn tabulate_info_check_contract() {
    let dir = tempfile::tempdir().unwrap();
    let t = tabulate(
        dir.path(),
        "clear.table",
        &["--alpha", "0", "--sigma-a", "0,0,0"],
    );
    let info = json(&filum(&["info", t.to_str().unwrap(), "--json"]));
    assert_eq!(info["res_deg"], 10.0);
    assert_eq!(info["n_theta"], 18);
    assert_eq!(info["n_phi"], 36);
    assert_eq!(info["channels"], 3);
    assert_eq!(
        info["bytes"].as_u64().unwrap(),
        std::fs::metadata(&t).unwrap().len()
    );
    for k in ["min", "max", "mean"] {
        assert!(info["albedo"][k].is_f64(), "albedo.{k}");
    }
    assert_eq!(info["metadata"]["source"]["model"], "chiang");

    let c = json(&filum(&["check", t.to_str().unwrap(), "--json"]));
    let theta = c["theta_deg"].as_array().unwrap();
    for key in ["albedo_by_theta_i", "furnace_by_theta_o"] {
        let rows = c[key].as_array().unwrap();
        assert_eq!(rows.len(), 18);
        for (i, th) in theta.iter().enumerate() {
            let th = th.as_f64().unwrap();
            let v = rows[i].as_f64().unwrap();
            if (30.0..=150.0).contains(&th) {
                assert!((0.95..=1.05).contains(&v), "{key} at theta {th}: {v}");
            }
        }
    }
    for key in ["reciprocity_nrmse", "mirror_nrmse"] {
        assert!(c[key].is_f64(), "{key}");
    }
    assert_eq!(c["mirror_nrmse"], 0.0);
    assert_eq!(c["negative_cells"], 0);
    assert_eq!(c["nan_cells"], 0);
    assert!(c["albedo"]["mean"].is_f64());
}

#[test]
fn sample_and_slice_write_their_files() {
    let dir = tempfile::tempdir().unwrap();
    let t = tabulate(
        dir.path(),
        "dyed",
        &["--alpha", "2", "--sigma-a", "0.2,0.5,1"],
    );
    let npy = dir.path().join("s.npy");
    let v = json(&filum(&[
        "sample",
        t.to_str().unwrap(),
        "--theta-i",
        "60",
        "--phi-i",
        "20",
        "-n",
        "5000",
        "-o",
        npy.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(v["n"], 5000);
    let bytes = std::fs::read(&npy).unwrap();
    let h = filum_core::npy::parse_header(&bytes).unwrap();
    assert_eq!(h.shape, vec![5000, 4]);
    assert_eq!(bytes.len(), h.data_offset + 5000 * 4 * 4);
    let vals: &[f32] = bytemuck::cast_slice(&bytes[h.data_offset..]);
    for row in vals.chunks(4) {
        assert!((0.0..=std::f32::consts::PI).contains(&row[0]));
        assert!((0.0..std::f32::consts::TAU).contains(&row[1]));
        assert!(row[2] > 0.0 && row[3] > 0.0);
    }
    let (mw, a) = (
        v["mean_weight"].as_f64().unwrap(),
        v["albedo"].as_f64().unwrap(),
    );
    assert!((mw - a).abs() < 0.02 * a, "mean weight {mw} vs albedo {a}");

    let png = dir.path().join("slice.png");
    let v = json(&filum(&[
        "slice",
        t.to_str().unwrap(),
        "--theta-i",
        "60",
        "-o",
        png.to_str().unwrap(),
        "--log",
        "--json",
    ]));
    assert_eq!(v["cell"][0], 6);
    let img = std::fs::read(&png).unwrap();
    assert_eq!(&img[1..4], b"PNG");
}

#[test]
fn the_version_names_the_commit_built() {
    let out = filum(&["--version"]);
    assert!(out.status.success());
    let v = String::from_utf8(out.stdout).unwrap();
    assert!(
        v.starts_with(&format!("filum {}", env!("CARGO_PKG_VERSION"))),
        "{v}"
    );
    // Built from a git checkout (as CI's clean clone is): the commit's first 12 digits.
    let head = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output();
    if let Some(h) = head.ok().filter(|h| h.status.success()) {
        let rev = String::from_utf8(h.stdout).unwrap();
        assert!(v.contains(&format!("(git {})", rev.trim())), "{v}");
    }
}

#[test]
fn bad_arguments_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("x");
    let o = o.to_str().unwrap();
    expect_input_error(
        &filum(&["tabulate", "--res", "7", "-o", o]),
        "does not divide 180",
    );
    expect_input_error(
        &filum(&["tabulate", "--res", "10", "--eta", "0.9", "-o", o]),
        "--eta",
    );
    expect_input_error(
        &filum(&["tabulate", "--res", "10", "--beta-m", "0", "-o", o]),
        "--beta-m",
    );
    expect_input_error(
        &filum(&["tabulate", "--res", "10", "--sigma-a", "1,2", "-o", o]),
        "sigma-a",
    );
    expect_input_error(
        &filum(&["tabulate", "--res", "10", "--sigma-a", "-1", "-o", o]),
        "sigma-a",
    );
    expect_input_error(&filum(&["tabulate", "--no-such-flag"]), "no-such-flag");
    expect_input_error(&filum(&["info"]), "FILE");
    assert!(!Path::new(o).exists(), "a failed command left a file");
    let t = tabulate(dir.path(), "t", &[]);
    let t = t.to_str().unwrap();
    expect_input_error(
        &filum(&["slice", t, "--theta-i", "200", "-o", o]),
        "--theta-i 200",
    );
    expect_input_error(
        &filum(&["sample", t, "--theta-i", "30", "-n", "0", "-o", o]),
        "-n 0",
    );
    // A negative number is a value wherever it is given, so the check that refuses it says
    // why (clap alone would take `-0.5` for an unknown short flag `-0`).
    for (args, told) in [
        (
            &[
                "simulate",
                "--fiber",
                "cotton",
                "--target-noise",
                "-0.5",
                "-o",
                o,
            ][..],
            "--target-noise -0.5: need a split_half_nrmse in (0, 1)",
        ),
        (
            &["slice", t, "--theta-i", "-30", "-o", o][..],
            "--theta-i -30",
        ),
        (&["tabulate", "--res", "-10", "-o", o][..], "--res -10"),
    ] {
        expect_input_error(&filum(args), told);
    }
    assert!(!Path::new(o).exists(), "a failed command left a file");
}

#[test]
fn bad_files_exit_2_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let good = tabulate(dir.path(), "good", &[]);
    let bytes = std::fs::read(&good).unwrap();
    let write = |name: &str, b: &[u8]| {
        let p = dir.path().join(name);
        std::fs::write(&p, b).unwrap();
        p
    };
    let mut magic = bytes.clone();
    magic[1] = b'X';
    let mut nan = bytes.clone();
    let off = filum_core::npy::parse_header(&bytes).unwrap().data_offset + 400;
    nan[off..off + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    let mut neg = bytes.clone();
    neg[off..off + 4].copy_from_slice(&(-0.5f32).to_le_bytes());
    let mut version = bytes.clone();
    let n = version.len();
    version[n - 16] = 42;
    let cases = [
        (write("magic", &magic), "bad magic"),
        (write("trunc", &bytes[..bytes.len() / 3]), "truncated"),
        (write("nan", &nan), "non-finite"),
        (write("neg", &neg), "negative"),
        (
            write("version", &version),
            "unknown filum table format version 42",
        ),
        (write("text", b"hello, I am not a table"), "bad magic"),
        (dir.path().join("does-not-exist"), "does-not-exist"),
    ];
    let png_out = dir.path().join("slice-out.png");
    for (p, needle) in &cases {
        let ps = p.to_str().unwrap();
        for cmd in [
            vec!["info", ps, "--json"],
            vec![
                "slice",
                ps,
                "--theta-i",
                "90",
                "-o",
                png_out.to_str().unwrap(),
            ],
        ] {
            let out = filum(&cmd);
            // The slice at 90 degrees does not hold the damaged value: slice checks only what it reads.
            if (*needle == "non-finite" || *needle == "negative") && cmd[0] == "slice" {
                continue;
            }
            expect_input_error(&out, needle);
            expect_input_error(&out, ps);
        }
    }
    // check reports bad values instead of refusing the file.
    let c = json(&filum(&[
        "check",
        dir.path().join("nan").to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(c["nan_cells"], 1);
    let c = json(&filum(&[
        "check",
        dir.path().join("neg").to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(c["negative_cells"], 1);
}

#[test]
fn demo_runs_and_writes_its_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let v = json(&filum(&[
        "demo",
        "--out",
        out.to_str().unwrap(),
        "--quick",
        "--json",
    ]));
    // The cloth render: an image of the asked size, shaded by the simulated cotton's mixture.
    let png = std::fs::read(out.join("cotton_patch.png")).unwrap();
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 40);
    assert_eq!(v["render"]["render"]["spp"], 1);
    assert!(v["render"]["scene"]["segments"].as_u64().unwrap() > 300_000);
    let m = v["render"]["render"]["mean_radiance"].as_array().unwrap();
    assert!(
        m.iter()
            .all(|x| x.as_f64().unwrap() > 0.0 && x.as_f64().unwrap() < 10.0),
        "{m:?}"
    );
    // The figures, typed: what the demo wrote beside its files is what it printed, and it
    // reads back into the library's report type.
    let file: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("demo.json")).unwrap()).unwrap();
    let mut printed = v.clone();
    printed.as_object_mut().unwrap().remove("report");
    assert_eq!(file, printed);
    let typed: filum_report::demo::DemoReport = serde_json::from_value(file).unwrap();
    // Physics, not just files: every clear preset conserves energy within its noise, and its
    // table is as reciprocal as its noise allows.
    for (name, p) in &typed.simulated {
        let s = &p.simulation;
        let (_, optics) = filum_simulate::fiber::preset(name)
            .unwrap()
            .build(p.dos)
            .unwrap();
        let sum = p.check.albedo.mean + s.microfacet_loss + s.energy_lost;
        if optics.sigma_a == [0.0; 3] {
            assert!((sum - 1.0).abs() < 0.01, "{name}: albedo + losses = {sum}");
        } else {
            assert!(sum < 1.0, "{name} absorbs, yet albedo + losses = {sum}");
        }
        assert!(
            p.check.reciprocity_nrmse < 2.0 * s.split_half_nrmse + 0.02,
            "{name}: reciprocity {} against noise {}",
            p.check.reciprocity_nrmse,
            s.split_half_nrmse
        );
    }
    for f in ["clear", "dyed"] {
        let r = &typed.reference[f];
        assert!(r.table.exists());
        assert_eq!(r.slices.len(), 3);
        // A clear fiber absorbs nothing: no incoming direction loses energy (near the axis the
        // Chiang model's albedo exceeds 1, as it is not reciprocal: crates/simulate/src/chiang.rs).
        if f == "clear" {
            assert!(r.check.albedo.min > 0.97, "{f}: {:?}", r.check.albedo);
        }
        assert!(r.gmm.errors.nrmse < 0.5 && r.gmm.compression_ratio > 1.0);
        assert!(
            r.sh.nrmse.windows(2).all(|w| w[1] <= w[0] + 1e-9),
            "SH error grows"
        );
    }
    // The report: every picture and link it names is beside it, nothing points outside.
    let r = &v["report"];
    assert_eq!(r["demo_found"], true);
    assert_eq!(r["missing_images"].as_array().unwrap().len(), 0, "{r}");
    let report = out.join("report");
    let html = std::fs::read_to_string(report.join("index.html")).unwrap();
    let refs = page_references(&html);
    assert!(refs.len() >= 12, "{refs:?}");
    for target in &refs {
        assert!(!target.contains("://"), "an external reference {target}");
        assert!(report.join(target).is_file(), "{target} missing");
    }
    for section in [
        "1. Simulate",
        "3. Analyse",
        "4. Compress",
        "5. Recolour",
        "6. Render",
    ] {
        assert!(html.contains(section), "no section {section}");
    }
    // Every simulated preset is in its table.
    for (name, _) in filum_simulate::fiber::PRESETS {
        assert!(html.contains(&format!("<td>{name}</td>")), "{name} missing");
    }
    // The page in a browser: it loads with no console message, and a screenshot is taken.
    match chromium() {
        Some(browser) => {
            let shot = dir.path().join("report.png");
            let out = std::process::Command::new(browser)
                .args([
                    "--headless",
                    "--no-sandbox",
                    "--disable-gpu",
                    "--enable-logging=stderr",
                    "--v=0",
                    "--window-size=1200,1800",
                ])
                .arg(format!("--screenshot={}", shot.display()))
                .arg(format!("file://{}", report.join("index.html").display()))
                .output()
                .unwrap();
            let log = String::from_utf8_lossy(&out.stderr);
            assert!(out.status.success(), "chromium failed: {log}");
            assert!(!log.contains("CONSOLE"), "console messages: {log}");
            assert!(std::fs::metadata(&shot).unwrap().len() > 10_000);
            if let Ok(keep) = std::env::var("FILUM_REPORT_SCREENSHOT") {
                std::fs::copy(&shot, keep).unwrap();
            }
        }
        None => eprintln!(
            "no Chromium here: the report's browser check is skipped (.ci/run installs it)"
        ),
    }
}

/// A Chromium on the PATH, if there is one.
fn chromium() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .flat_map(|name| std::env::split_paths(&path).map(move |d| d.join(name)))
        .find(|p| p.is_file())
}

/// The `src` and `href` targets of a page.
fn page_references(html: &str) -> Vec<String> {
    let mut out = Vec::new();
    for attr in ["src=\"", "href=\""] {
        let mut rest = html;
        while let Some(i) = rest.find(attr) {
            rest = &rest[i + attr.len()..];
            let j = rest.find('"').unwrap();
            out.push(rest[..j].to_string());
            rest = &rest[j..];
        }
    }
    out
}

#[test]
fn a_report_of_a_folder_without_a_demo_says_what_to_run() {
    let dir = tempfile::tempdir().unwrap();
    let from = dir.path().join("empty");
    std::fs::create_dir(&from).unwrap();
    let out = dir.path().join("report");
    let v = json(&filum(&[
        "report",
        "--from",
        from.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(v["demo_found"], false);
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("has not run yet") && html.contains("filum demo --out"));
    assert_eq!(html.matches("has not run yet").count(), 7, "{html}");
    // Not a folder: refused with the reason.
    let f = dir.path().join("file");
    std::fs::write(&f, b"x").unwrap();
    let out2 = filum(&[
        "report",
        "--from",
        f.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(out2.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out2.stderr).contains("not a folder"));
}

#[test]
fn sh_reports_curves_for_one_and_several_tables() {
    let dir = tempfile::tempdir().unwrap();
    let rough = tabulate(dir.path(), "rough", &["--beta-m", "0.5", "--beta-n", "0.6"]);
    let sharp = tabulate(
        dir.path(),
        "sharp",
        &["--beta-m", "0.15", "--beta-n", "0.2"],
    );
    let v = json(&filum(&[
        "sh",
        rough.to_str().unwrap(),
        "--max-level",
        "12",
        "--json",
    ]));
    assert_eq!(v["levels"].as_array().unwrap().len(), 12);
    assert_eq!(v["nrmse"].as_array().unwrap().len(), 12);
    assert_eq!(v["bytes_at"].as_array().unwrap().len(), 12);
    for k in ["0.1", "0.05", "0.01"] {
        assert!(
            v["levels_for_nrmse"].get(k).is_some(),
            "levels_for_nrmse.{k}"
        );
    }
    assert!(v["min_value"].is_f64() && v["seconds"].is_f64());
    let png = dir.path().join("sh.png");
    let v = json(&filum(&[
        "sh",
        rough.to_str().unwrap(),
        sharp.to_str().unwrap(),
        "--max-level",
        "12",
        "--plot",
        png.to_str().unwrap(),
        "--json",
    ]));
    let t = v["tables"].as_array().unwrap();
    assert_eq!(t.len(), 2);
    let e = |i: usize| t[i]["nrmse"][9].as_f64().unwrap();
    assert!(
        e(0) < e(1),
        "the rough fiber needs fewer levels: {} vs {}",
        e(0),
        e(1)
    );
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    expect_input_error(
        &filum(&["sh", rough.to_str().unwrap(), "--max-level", "40"]),
        "supports 1 to 18 levels",
    );
}

#[test]
fn fit_compare_export_and_models_everywhere() {
    let dir = tempfile::tempdir().unwrap();
    let t = tabulate(
        dir.path(),
        "t",
        &["--alpha", "1", "--sigma-a", "0.1,0.3,0.6"],
    );
    let ts = t.to_str().unwrap();
    let m = dir.path().join("m.gmm");
    let ms = m.to_str().unwrap();
    let v = json(&filum(&[
        "fit",
        ts,
        "--components",
        "6",
        "-o",
        ms,
        "--json",
    ]));
    for k in [
        "bytes",
        "nrmse",
        "nrmse_slice_mean",
        "edge_nrmse",
        "seconds",
        "components",
        "compression_ratio",
    ] {
        assert!(v.get(k).is_some(), "fit --json lacks {k}");
    }
    assert_eq!(
        v["bytes"].as_u64().unwrap(),
        std::fs::metadata(&m).unwrap().len()
    );
    assert!(v["compression_ratio"].as_f64().unwrap() > 100.0);
    assert!(v["nrmse"].as_f64().unwrap() < 0.2, "{}", v["nrmse"]);
    // compare gives the same errors and writes the pictures.
    let pics = dir.path().join("pics");
    let c = json(&filum(&[
        "compare",
        ts,
        ms,
        "--plot",
        pics.to_str().unwrap(),
        "--json",
    ]));
    assert!((c["nrmse"].as_f64().unwrap() - v["nrmse"].as_f64().unwrap()).abs() < 1e-9);
    assert_eq!(c["pictures"].as_array().unwrap().len(), 3);
    // A table compared with itself has no error.
    let same = json(&filum(&["compare", ts, ts, "--json"]));
    assert!(same["nrmse"].as_f64().unwrap() < 1e-6);
    // info and sample take models.
    let i = json(&filum(&["info", ms, "--json"]));
    assert_eq!(i["kind"], "model");
    for k in ["res_deg", "n_theta", "n_phi", "channels", "bytes"] {
        assert!(i.get(k).is_some(), "info lacks {k}");
    }
    let npy = dir.path().join("s.npy");
    let s = json(&filum(&[
        "sample",
        ms,
        "--theta-i",
        "50",
        "-n",
        "4000",
        "-o",
        npy.to_str().unwrap(),
        "--json",
    ]));
    let (mw, a) = (
        s["mean_weight"].as_f64().unwrap(),
        s["albedo"].as_f64().unwrap(),
    );
    assert!((mw - a).abs() < 0.03 * a, "mean weight {mw} vs albedo {a}");
    let j = dir.path().join("m.json");
    json(&filum(&["export", ms, "-o", j.to_str().unwrap(), "--json"]));
    let e: serde_json::Value = serde_json::from_slice(&std::fs::read(&j).unwrap()).unwrap();
    assert_eq!(e["metadata"]["components"], 6);
    // The rate-distortion sweep.
    let rd = dir.path().join("rd.png");
    let sw = json(&filum(&[
        "fit",
        ts,
        "--sweep",
        "-k",
        "2,4",
        "--incoming-res",
        "10,20",
        "--joint",
        "4",
        "--plot",
        rd.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(sw["sweep"].as_array().unwrap().len(), 4);
    assert!(sw["joint"][0]["nrmse"].as_f64().unwrap() > 0.0);
    assert_eq!(&std::fs::read(&rd).unwrap()[1..4], b"PNG");
    // Bad input.
    let mut b = std::fs::read(&m).unwrap();
    b.truncate(b.len() - 5);
    let bad = dir.path().join("bad.gmm");
    std::fs::write(&bad, &b).unwrap();
    expect_input_error(&filum(&["info", bad.to_str().unwrap()]), "truncated");
    expect_input_error(&filum(&["fit", ts, "-k", "0", "-o", ms]), "--components 0");
    expect_input_error(&filum(&["fit", ts, "-k", "4"]), "--output");
    expect_input_error(&filum(&["compare", ts, bad.to_str().unwrap()]), "truncated");
}

fn write_f64(path: &Path, shape: &[usize], v: &[f64]) {
    let mut b = Vec::new();
    filum_core::npy::write_f64(&mut b, shape, v).unwrap();
    std::fs::write(path, b).unwrap();
}

fn read_f64(path: &Path) -> (Vec<usize>, Vec<f64>) {
    filum_core::npy::read_f64(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn eval_sample_and_albedo_at_given_directions_agree_with_each_other() {
    let dir = tempfile::tempdir().unwrap();
    let t = tabulate(dir.path(), "t", &["--sigma-a", "0.2,0.5,1"]);
    let t = t.to_str().unwrap();
    let p = |n: &str| dir.path().join(n);
    let n = 4000;
    let wi = filum_core::Dir::from_degrees(55.0, 30.0).to_vec();
    // Row k: wi fixed, u on a scrambled lattice.
    let mut rows = Vec::new();
    for k in 0..n {
        let u = [
            (k as f64 + 0.5) / n as f64,
            ((k * 1597) % n) as f64 / n as f64,
            ((k * 2897) % n) as f64 / n as f64,
        ];
        rows.extend_from_slice(&[wi.x, wi.y, wi.z, u[0], u[1], u[2]]);
    }
    write_f64(&p("u.npy"), &[n, 6], &rows);
    let (i, o) = (p("u.npy"), p("s.npy"));
    let v = json(&filum(&[
        "eval",
        t,
        i.to_str().unwrap(),
        "--query",
        "sample",
        "-o",
        o.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(v["rows"], n);
    assert_eq!(v["columns"].as_array().unwrap().len(), 7);
    let (shape, s) = read_f64(&o);
    assert_eq!(shape, [n, 7]);
    // Evaluate at the sampled directions: weight = f / pdf and the pdfs agree exactly.
    let mut pairs = Vec::new();
    for r in s.chunks(7) {
        pairs.extend_from_slice(&[wi.x, wi.y, wi.z, r[0], r[1], r[2]]);
    }
    write_f64(&p("pairs.npy"), &[n, 6], &pairs);
    let e = p("e.npy");
    json(&filum(&[
        "eval",
        t,
        p("pairs.npy").to_str().unwrap(),
        "-o",
        e.to_str().unwrap(),
        "--json",
    ]));
    let (_, f) = read_f64(&e);
    let mut mean = [0.0; 3];
    for (r, fp) in s.chunks(7).zip(f.chunks(4)) {
        assert_eq!(r[6], fp[3], "pdf of a sample = pdf at its direction");
        for c in 0..3 {
            let w = (fp[c] as f32 / fp[3] as f32) as f64;
            assert!(
                (r[3 + c] - w).abs() <= 1e-6 * w,
                "weight {} vs f/pdf {w}",
                r[3 + c]
            );
            mean[c] += r[3 + c] / n as f64;
        }
    }
    write_f64(&p("wi.npy"), &[1, 3], &[wi.x, wi.y, wi.z]);
    let a = p("a.npy");
    json(&filum(&[
        "eval",
        t,
        p("wi.npy").to_str().unwrap(),
        "--query",
        "albedo",
        "-o",
        a.to_str().unwrap(),
        "--json",
    ]));
    let (_, albedo) = read_f64(&a);
    for c in 0..3 {
        assert!(
            (mean[c] - albedo[c]).abs() < 0.02 * albedo[c],
            "channel {c}: mean weight {} vs albedo {}",
            mean[c],
            albedo[c]
        );
    }
    // Bad input names the file, the row or the shape.
    expect_input_error(
        &filum(&[
            "eval",
            t,
            p("wi.npy").to_str().unwrap(),
            "-o",
            p("x.npy").to_str().unwrap(),
        ]),
        "this query reads N x 6 rows",
    );
    write_f64(&p("bad.npy"), &[1, 6], &[0.0, 0.0, 2.0, 0.0, 0.0, 1.0]);
    expect_input_error(
        &filum(&[
            "eval",
            t,
            p("bad.npy").to_str().unwrap(),
            "-o",
            p("x.npy").to_str().unwrap(),
        ]),
        "wi[0] = (0, 0, 2): not a unit vector",
    );
    assert!(!p("x.npy").exists());
}

#[test]
fn the_library_runs_a_command_in_process_with_the_binarys_report() {
    let dir = tempfile::tempdir().unwrap();
    let t = tabulate(dir.path(), "t", &[]);
    let t = t.to_str().unwrap();
    let from_binary = json(&filum(&["check", t, "--json"]));
    let in_process = filum_cli::run_json(&["check", t]).unwrap();
    assert_eq!(in_process, from_binary);
    match filum_cli::run_json(&["check", t, "--no-such-flag"]) {
        Err(filum_cli::RunError::Usage { message, kind }) => {
            assert_eq!(kind, clap::error::ErrorKind::UnknownArgument);
            assert!(message.contains("--no-such-flag"), "{message}");
            assert!(!message.contains("Usage:"), "{message}");
        }
        r => panic!("an unknown flag is a usage error: {r:?}"),
    }
    match filum_cli::run_json(&["check", "/nonexistent.filum"]) {
        Err(filum_cli::RunError::Failed(e)) => assert_eq!(e.exit_code(), 2),
        r => panic!("a missing file fails the command: {r:?}"),
    }
    assert!(filum_cli::help(&["dos", "study"])
        .unwrap()
        .contains("Usage"));
    assert!(filum_cli::subcommands(&[])
        .unwrap()
        .contains(&"eval".to_string()));
}

/// What bash offers after `words` (the last one being completed), with the script of `filum
/// completions bash` loaded, as a user's shell would run it.
fn bash_completes(script: &Path, words: &[&str]) -> Vec<String> {
    let line = words.join(" ");
    let quoted: Vec<String> = words.iter().map(|w| format!("'{w}'")).collect();
    let program = format!(
        "source '{}'; COMP_WORDS=({}); COMP_CWORD={}; COMP_LINE='{line}'; COMP_POINT={}; \
         _filum filum '{}' '{}'; printf '%s\\n' \"${{COMPREPLY[@]}}\"",
        script.display(),
        quoted.join(" "),
        words.len() - 1,
        line.len(),
        words[words.len() - 1],
        words[words.len().saturating_sub(2)],
    );
    let out = std::process::Command::new("bash")
        .args(["--norc", "-c", &program])
        .output()
        .expect("bash runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .map(str::to_string)
        .collect()
}

#[test]
fn completions_complete_commands_options_and_values_in_bash() {
    for shell in ["bash", "zsh", "fish", "elvish", "powershell"] {
        let out = filum(&["completions", shell]);
        assert!(out.status.success(), "{shell}");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            text.contains("simulate") && text.contains("target-noise"),
            "{shell}"
        );
    }
    expect_input_error(&filum(&["completions", "tcsh"]), "tcsh");
    if std::process::Command::new("bash")
        .arg("--version")
        .output()
        .is_err()
    {
        eprintln!("skipped the bash run: no bash");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("filum.bash");
    std::fs::write(&script, filum(&["completions", "bash"]).stdout).unwrap();
    let offered = bash_completes(&script, &["filum", "sim"]);
    assert_eq!(offered, ["simulate"], "commands");
    let offered = bash_completes(&script, &["filum", "simulate", "--target-n"]);
    assert_eq!(offered, ["--target-noise"], "options");
    let offered = bash_completes(&script, &["filum", "simulate", "--estimator", ""]);
    for e in ["auto", "bin", "split", "splat"] {
        assert!(offered.contains(&e.to_string()), "values: {offered:?}");
    }
    let offered = bash_completes(&script, &["filum", "dos", "rec"]);
    assert_eq!(offered, ["recolour"], "nested commands");
}
