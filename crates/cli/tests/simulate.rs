//! End-to-end tests of `filum simulate`, `filum merge` and `filum fibers`.

mod common;
use common::{assert_keys, cmd, expect_input_error, filum, json, names};

#[test]
fn polyester_at_10_degrees_conserves_energy_and_is_symmetric_within_noise() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("poly.table");
    let t = t.to_str().unwrap();
    let v = json(
        &cmd("simulate --fiber polyester --dos 0 --res 10 --samples 3000 --json -o")
            .arg(t)
            .run(),
    );
    assert_keys(
        &v,
        &[
            "paths",
            "seconds",
            "paths_per_s",
            "energy_lost",
            "microfacet_loss",
            "albedo",
            "split_half_nrmse",
        ],
    );
    assert_eq!(v["paths"].as_u64(), Some(3000 * 18 * 36));
    let albedo = v["albedo"]["mean"].as_f64().unwrap();
    let loss = v["microfacet_loss"].as_f64().unwrap() + v["energy_lost"].as_f64().unwrap();
    assert!(
        (albedo + loss - 1.0).abs() < 0.01 && (albedo - 1.0).abs() < 0.01,
        "albedo {albedo} + losses {loss}"
    );
    let noise = v["split_half_nrmse"].as_f64().unwrap();
    let c = json(&filum(&["check", t, "--json"]));
    let (rec, mir) = (
        c["reciprocity_nrmse"].as_f64().unwrap(),
        c["mirror_nrmse"].as_f64().unwrap(),
    );
    // Comparing a noisy table with its own mirror image carries sqrt(2) of its noise, which
    // is what split_half_nrmse (the noise of a half table) measures.
    assert!(
        rec < 1.5 * noise && mir < 1.5 * noise,
        "noise {noise}, reciprocity {rec}, mirror {mir}"
    );
    let info = json(&filum(&["info", t, "--json"]));
    assert_eq!(info["metadata"]["source"]["model"], "polyester");
    assert_eq!(info["metadata"]["depth_of_shade"], 0.0);
    assert_eq!(info["metadata"]["samples_per_cell"], 3000);
}

#[test]
fn the_sampler_is_chosen_recorded_and_keeps_the_table() {
    // Polyester at 10 degrees by both samplers: each is recorded in --json and in the table's
    // metadata; the Sobol sampler (the default) has less noise, and the two tables agree
    // within their combined noise.
    let dir = tempfile::tempdir().unwrap();
    let run = |sampler: Option<&str>| {
        let t = dir.path().join(format!("{sampler:?}.table"));
        let t = t.to_str().unwrap().to_string();
        let mut args = vec![
            "simulate",
            "--fiber",
            "polyester",
            "--dos",
            "1",
            "--res",
            "10",
            "--samples",
            "3000",
        ];
        if let Some(s) = sampler {
            args.extend(["--sampler", s]);
        }
        args.extend(["-o", &t, "--json"]);
        let v = json(&filum(&args));
        let info = json(&filum(&["info", &t, "--json"]));
        assert_eq!(
            info["metadata"]["source"]["params"]["sampler"],
            v["sampler"]
        );
        (t.clone(), v)
    };
    let (sobol, vs) = run(None);
    let (random, vr) = run(Some("random"));
    assert_eq!(vs["sampler"], "sobol");
    assert_eq!(vr["sampler"], "random");
    let noise = |v: &serde_json::Value| v["split_half_nrmse"].as_f64().unwrap();
    eprintln!("noise sobol {:.4}, random {:.4}", noise(&vs), noise(&vr));
    assert!(noise(&vs) < 0.9 * noise(&vr));
    let c = json(&filum(&["compare", &random, &sobol, "--json"]));
    let d = c["nrmse"].as_f64().unwrap();
    let both = (noise(&vs).powi(2) + noise(&vr).powi(2)).sqrt() / std::f64::consts::SQRT_2;
    assert!(
        d < 1.3 * both,
        "sobol vs random {d:.4}, combined noise {both:.4}"
    );
    expect_input_error(
        &cmd("simulate --fiber polyester --sampler halton -o x").run(),
        "halton",
    );
}

/// Runs `filum simulate ARGS MORE`.
fn simulate(args: &[&str], more: &[&str]) -> std::process::Output {
    filum(&[&["simulate"][..], args, more].concat())
}

/// Runs `filum simulate ARGS --shard i/n` for every i into `dir/s{i}`, checking each report's
/// `kind`; returns the shard files in order.
fn simulate_shards(args: &[&str], n: usize, dir: &std::path::Path, kind: &str) -> Vec<String> {
    (0..n)
        .map(|i| {
            let s = dir.join(format!("s{i}")).to_str().unwrap().to_string();
            let shard = format!("{i}/{n}");
            let v = json(&simulate(args, &["--shard", &shard, "-o", &s, "--json"]));
            assert_eq!(v["kind"], kind);
            s
        })
        .collect()
}

#[test]
fn shards_merge_into_the_whole_run() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let common = [
        "--fiber",
        "cotton",
        "--dos",
        "1.5",
        "--res",
        "30",
        "--samples",
        "400",
        "--seed",
        "3",
    ];
    let whole = p("whole");
    // Shards are forward-only (their reciprocal estimates would come from other shards), so
    // the whole run they reproduce bit for bit is one without reciprocity.
    json(&simulate(
        &common,
        &["--reciprocity", "off", "-o", &whole, "--json"],
    ));
    let shards = simulate_shards(&common, 3, dir.path(), "shard");
    expect_input_error(
        &simulate(
            &common,
            &["--shard", "0/3", "--reciprocity", "on", "-o", &p("r")],
        ),
        "--reciprocity on: a shard",
    );
    // A shard is not a table, but `info` describes it.
    expect_input_error(&filum(&["check", &shards[0]]), "filum merge");
    let i = json(&filum(&["info", &shards[1], "--json"]));
    assert_eq!(i["kind"], "shard");
    assert_eq!(i["cells"], serde_json::json!([24, 48]));
    assert_eq!(i["total_cells"], 72);
    let merged = p("merged");
    let mut args = vec!["merge", "-o", merged.as_str(), "--json"];
    args.extend(shards.iter().rev().map(|s| s.as_str()));
    let v = json(&filum(&args));
    assert_eq!(v["shards"], 3);
    // Bit-identical values: the same bytes after the header.
    let (a, b) = (
        std::fs::read(&whole).unwrap(),
        std::fs::read(&merged).unwrap(),
    );
    assert_eq!(a.len(), b.len());
    assert!(a == b, "merged table differs from the whole run");
    // A missing shard and a stranger are refused.
    expect_input_error(
        &filum(&["merge", "-o", &p("m2"), &shards[0], &shards[2]]),
        "missing",
    );
    let stranger = p("stranger");
    json(
        &cmd(
            "simulate --fiber cotton --dos 2 --res 30 --samples 400 --seed 3 --cells 0..10 --json",
        )
        .arg("-o")
        .arg(&stranger)
        .run(),
    );
    expect_input_error(
        &filum(&["merge", "-o", &p("m3"), &shards[1], &shards[2], &stranger]),
        "differ in",
    );
}

#[test]
fn recolourable_shards_merge_into_the_whole_record() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let common = [
        "--fiber",
        "polyester",
        "--res",
        "30",
        "--samples",
        "300",
        "--seed",
        "5",
        "--recolourable",
    ];
    // A whole record takes reciprocal estimates by default, as a table does; shards cannot
    // (their reciprocal estimates would come from the other shards), so merged shards are the
    // whole record traced with --reciprocity off.
    let reciprocal = json(&simulate(&common, &["-o", &p("r.rcl"), "--json"]));
    assert_eq!(
        (&reciprocal["kind"], &reciprocal["reciprocal"]),
        (&"recolourable".into(), &true.into())
    );
    expect_input_error(
        &simulate(
            &common,
            &["--reciprocity", "on", "--shard", "0/2", "-o", &p("s.rcl")],
        ),
        "--reciprocity on: a shard",
    );
    let whole = p("whole.rcl");
    let w = json(&simulate(
        &common,
        &["--reciprocity", "off", "-o", &whole, "--json"],
    ));
    assert_eq!(
        (&w["kind"], &w["reciprocal"]),
        (&"recolourable".into(), &false.into())
    );
    let shards = simulate_shards(&common, 2, dir.path(), "recolourable shard");
    let i = json(&filum(&["info", &shards[0], "--json"]));
    assert_eq!(
        (&i["kind"], &i["of"]),
        (&"shard".into(), &"recolourable".into())
    );
    let merged = p("merged.rcl");
    let v = json(&filum(&[
        "merge", "-o", &merged, &shards[1], &shards[0], "--json",
    ]));
    assert_eq!(v["kind"], "recolourable");
    assert_eq!(v["paths"], w["paths"]);
    assert!(
        (v["split_half_nrmse"].as_f64().unwrap() - w["split_half_nrmse"].as_f64().unwrap()).abs()
            < 1e-12
    );
    // The records differ only in their wall-clock figures, so any DoS recoloured from them is
    // the same table, byte for byte.
    for (rec, out) in [(&whole, p("w.filum")), (&merged, p("m.filum"))] {
        json(&filum(&[
            "dos", "recolour", rec, "--dos", "2", "-o", &out, "--json",
        ]));
    }
    assert!(
        std::fs::read(p("w.filum")).unwrap() == std::fs::read(p("m.filum")).unwrap(),
        "a DoS recoloured from merged shards differs from the whole record's"
    );
    // A table's shard does not belong with a record's.
    let table_shard = p("t0");
    json(
        &cmd("simulate --fiber polyester --res 30 --samples 300 --seed 5 --shard 1/2 --json -o")
            .arg(&table_shard)
            .run(),
    );
    expect_input_error(
        &filum(&["merge", "-o", &p("x"), &shards[0], &table_shard]),
        "one is a shard of a table, the other of a recolourable record",
    );
}

#[test]
fn fibers_list_print_and_check() {
    let v = json(&filum(&["fibers", "--json"]));
    let names = names(&v["fibers"]);
    for n in [
        "cotton",
        "silk",
        "polyester",
        "polyester_delustered",
        "nylon",
        "wool",
        "viscose",
    ] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
    }
    let out = filum(&["fibers", "wool", "--toml"]);
    assert!(out.status.success());
    let toml = String::from_utf8(out.stdout).unwrap();
    assert!(toml.contains("cuticle_tilt_deg") && toml.contains("# Fine (merino) wool"));
    // The printed TOML is a working starting point for a custom fiber.
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("my.toml");
    std::fs::write(&f, toml.replace("eta = 1.550", "eta = 1.56")).unwrap();
    let v = json(&filum(&["fibers", f.to_str().unwrap(), "--json"]));
    assert_eq!(v["eta"], 1.56);
    std::fs::write(&f, toml.replace("roughness = 0.05", "roughness = -0.05")).unwrap();
    expect_input_error(
        &filum(&["fibers", f.to_str().unwrap()]),
        "optics.roughness = -0.05",
    );
    let o = dir.path().join("never");
    let out = cmd("simulate --fiber")
        .arg(f.to_str().unwrap())
        .arg("--res=30")
        .arg("--samples=10")
        .arg("-o")
        .arg(o.to_str().unwrap())
        .run();
    expect_input_error(&out, "my.toml: optics.roughness");
    assert!(!o.exists(), "a failed simulation wrote its output");
}

#[test]
fn simulate_refuses_bad_arguments() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("x");
    let o = o.to_str().unwrap();
    let base = ["simulate", "--res", "30", "--samples", "10", "-o", o];
    expect_input_error(
        &filum(&[&base[..], &["--fiber", "satin"]].concat()),
        "unknown fiber \"satin\"",
    );
    expect_input_error(
        &filum(&[&base[..], &["--fiber", "cotton", "--dos", "-1"]].concat()),
        "--dos -1",
    );
    expect_input_error(
        &filum(&[&base[..], &["--fiber", "cotton", "--cells", "0..999"]].concat()),
        "--cells 0..999",
    );
    expect_input_error(
        &filum(&[&base[..], &["--fiber", "cotton", "--shard", "3/3"]].concat()),
        "0 <= I < N",
    );
    expect_input_error(
        &cmd("simulate --fiber cotton --res 7 --samples 10 -o")
            .arg(o)
            .run(),
        "--res",
    );
    // An output that cannot be written is refused before the work, not after it.
    let missing = dir.path().join("no/such/folder/t");
    let small = || cmd("simulate --fiber cotton --res 30 --samples 10 -o");
    expect_input_error(
        &small().arg(missing.to_str().unwrap()).run(),
        "does not exist",
    );
    expect_input_error(
        &small().arg(dir.path().to_str().unwrap()).run(),
        "is a folder",
    );
}

#[test]
fn a_run_into_a_log_tells_each_round() {
    // The test's stderr is a pipe, as a cluster job's log is: no bar can draw there, so each
    // round is one line with its paths and the noise so far, `--json` or not; `-q` keeps it
    // silent.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.filum");
    let args = [
        "--fiber",
        "polyester",
        "--res",
        "30",
        "--samples",
        "200",
        "--target-noise",
        "0.1",
        "-o",
        out.to_str().unwrap(),
    ];
    let run = simulate(&args, &[]);
    assert!(run.status.success());
    let log = String::from_utf8(run.stderr).unwrap();
    let lines: Vec<&str> = log.lines().collect();
    assert!(lines.len() >= 2, "{log}");
    assert!(
        lines[0].starts_with("filum: polyester round 1 (200 paths per cell, target 0.1): "),
        "{log}"
    );
    assert!(
        lines[1].contains("round 2 (") && lines[1].contains("so far"),
        "{log}"
    );
    // `--json` owns stdout only: the log still tells the rounds, and stdout stays one report.
    let scripted = simulate(&args, &["--json"]);
    let log = String::from_utf8_lossy(&scripted.stderr);
    assert!(
        log.lines().count() >= 2 && log.contains("round 2 ("),
        "{log}"
    );
    assert!(json(&scripted)["rounds"]
        .as_array()
        .is_some_and(|r| r.len() >= 2));
    let quiet = simulate(&args, &["-q", "--json"]);
    assert!(quiet.status.success());
    assert!(
        quiet.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&quiet.stderr)
    );
}
