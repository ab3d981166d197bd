//! Every command's `--json` output is its report type serialised, nothing more and nothing
//! less: each output is read back into its type (`filum_cli::reports`, unknown keys refused
//! where the type has no flattened part) and written again, and the two must be equal. A key
//! added beside the type, renamed, dropped or left NaN (JSON null in a number field) fails here.

mod common;
use common::{filum, json};
use filum_cli::reports;
use serde::{de::DeserializeOwned, Serialize};

/// Runs `filum ARGS --json` and checks its output against report type `T`.
fn check<T: DeserializeOwned + Serialize>(args: &[&str]) -> serde_json::Value {
    let v = json(&filum(&[args, &["--json"]].concat()));
    let typed: T = serde_json::from_value(v.clone())
        .unwrap_or_else(|e| panic!("filum {}: not its report type: {e}\n{v:#}", args.join(" ")));
    let back = serde_json::to_value(&typed).unwrap();
    assert_eq!(
        back,
        v,
        "filum {}: the output's keys are not its report type's",
        args.join(" ")
    );
    v
}

#[test]
fn every_commands_json_is_its_report_type() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let (t, m, s0, s1, rec) = (p("t.filum"), p("m.gmm"), p("s0"), p("s1"), p("r.rcl"));
    check::<reports::Tabulate>(&["tabulate", "--res", "30", "-o", &t, "-q"]);
    check::<reports::Check>(&["check", &t]);
    check::<reports::Info>(&["info", &t]);
    check::<reports::Slice>(&["slice", &t, "--theta-i", "60", "-o", &p("s.png")]);
    check::<reports::Fit>(&["fit", &t, "-k", "2", "-o", &m, "-q"]);
    check::<reports::FitSweep>(&["fit", &t, "--sweep", "-k", "1,2", "--joint", "2", "-q"]);
    check::<reports::Info>(&["info", &m]);
    check::<reports::Compare>(&["compare", &t, &m]);
    check::<reports::Export>(&["export", &m, "-o", &p("m.json")]);
    check::<reports::Sh>(&["sh", &t, "--max-level", "4", "-q"]);
    check::<reports::ShList>(&["sh", &t, &t, "--max-level", "4", "-q"]);
    check::<reports::Sample>(&[
        "sample",
        &t,
        "--theta-i",
        "60",
        "-n",
        "50",
        "-o",
        &p("x.npy"),
    ]);
    check::<reports::FiberList>(&["fibers"]);
    check::<reports::Fiber>(&["fibers", "cotton"]);
    check::<reports::SceneList>(&["scenes"]);
    check::<reports::Scene>(&["scenes", "one-fiber"]);

    // Simulation: a table, its shards, their merge; a recolourable record.
    let sim = [
        "simulate",
        "--fiber",
        "polyester",
        "--res",
        "30",
        "--samples",
        "50",
        "-q",
    ];
    let v = check::<reports::Simulate>(&[&sim[..], &["-o", &p("sim.filum")]].concat());
    assert_eq!(v["kind"], "table");
    for (i, s) in [(0, &s0), (1, &s1)] {
        let shard = format!("{i}/2");
        check::<reports::Simulate>(&[&sim[..], &["--shard", &shard, "-o", s]].concat());
    }
    check::<reports::Info>(&["info", &s0]);
    check::<reports::Merge>(&["merge", &s0, &s1, "-o", &p("merged.filum")]);
    let v = check::<reports::Simulate>(&[&sim[..], &["--recolourable", "-o", &rec]].concat());
    assert_eq!(v["kind"], "recolourable");
    let v = check::<reports::Info>(&["info", &rec]);
    assert_eq!(v["kind"], "recolourable");

    // Depths of shade.
    let (sw, rf) = (p("sweep"), p("ref"));
    for (out, seed) in [(&sw, "1"), (&rf, "2")] {
        check::<reports::DosSweep>(&[
            "dos",
            "sweep",
            "--fiber",
            "polyester",
            "--dos-range",
            "0.5..4",
            "--count",
            "4",
            "--res",
            "30",
            "--samples",
            "50",
            "--seed",
            seed,
            "-o",
            out,
            "-q",
        ]);
    }
    let anchors: Vec<String> = (0..3).map(|i| format!("{sw}/dos_{i:02}.filum")).collect();
    check::<reports::DosInterpolate>(&[
        "dos",
        "interpolate",
        &anchors[0],
        &anchors[2],
        "--dos",
        "1",
        "-o",
        &p("i.filum"),
    ]);
    check::<reports::DosRecolour>(&["dos", "recolour", &rec, "--dos", "2", "-o", &p("rc.filum")]);
    let fam = p("family");
    check::<reports::DosFamily>(&[
        "dos",
        "family",
        &rec,
        "--anchors",
        "0.5,4",
        "-k",
        "2",
        "-o",
        &fam,
        "-q",
    ]);
    check::<reports::DosStudy>(&[
        "dos",
        "study",
        &sw,
        "--reference",
        &rf,
        "--recolourable",
        &rec,
        "--family",
        &fam,
    ]);

    fn strs(v: &[String]) -> Vec<&str> {
        v.iter().map(String::as_str).collect()
    }
    // A dataset of two independent tables, and its study.
    let ds = p("ds");
    let make = |seeds: &str, dir: &str, noise: &str| -> Vec<String> {
        let line = format!(
            "dataset make --fibers polyester --dos 1 --seeds {seeds} --res 30 --target-noise \
             {noise} --samples 200 -o"
        );
        let mut args: Vec<String> = line.split_whitespace().map(String::from).collect();
        args.push(dir.to_string());
        args
    };
    let made = check::<reports::DatasetMake>(&strs(&make("1,2", &ds, "0.2")));
    assert_eq!(made["tables"].as_array().unwrap().len(), 2);
    let s = check::<reports::DatasetStudy>(&["dataset", "study", &ds, "-k", "2"]);
    assert!(s["fibers"][0]["fits"][0]["nrmse_independent"].is_number());
    // A pick of fibers and DoS: the same group's figures; picks the dataset lacks refused,
    // naming what it has.
    let picked = check::<reports::DatasetStudy>(&[
        "dataset",
        "study",
        &ds,
        "-k",
        "2",
        "--fibers",
        "polyester",
        "--dos",
        "1",
    ]);
    let fit_free = |v: &serde_json::Value| {
        let mut f = v["fibers"].clone();
        for x in f.as_array_mut().unwrap() {
            for fit in x["fits"].as_array_mut().unwrap() {
                fit.as_object_mut().unwrap().remove("seconds");
            }
        }
        f
    };
    assert_eq!(fit_free(&picked), fit_free(&s));
    for (flag, value, says) in [
        (
            "--fibers",
            "cotton",
            "--fibers cotton: no table of the dataset is of this fiber (it has polyester)",
        ),
        (
            "--dos",
            "2",
            "--dos 2: no table of the dataset is at this DoS (it has 1)",
        ),
    ] {
        common::expect_input_error(
            &filum(&["dataset", "study", &ds, "-k", "2", flag, value]),
            says,
        );
    }
    // SH levels beyond the default, and beyond the grid refused by the flag's name.
    let s =
        check::<reports::DatasetStudy>(&["dataset", "study", &ds, "-k", "2", "--max-level", "4"]);
    assert_eq!(s["fibers"][0]["max_level"], 4);
    assert_eq!(s["fibers"][0]["sh_nrmse"].as_array().unwrap().len(), 4);
    let too_many = filum(&[
        "dataset",
        "study",
        &ds,
        "-k",
        "2",
        "--max-level",
        "7",
        "--json",
    ]);
    common::expect_input_error(
        &too_many,
        "--max-level 7: a 30 degree grid supports 1 to 6 levels",
    );
    // Refused before the first spectrum, not after it.
    let err = String::from_utf8_lossy(&too_many.stderr);
    assert!(!err.contains("SH spectrum"), "{err}");
    // Mixtures at coarser incoming nodes: recorded, and blended between nodes, so no closer
    // to the table than mixtures at every cell's node; nodes finer than the cells refused
    // by the flag's name.
    let coarse = check::<reports::DatasetStudy>(&[
        "dataset",
        "study",
        &ds,
        "-k",
        "2",
        "--incoming-res",
        "60",
    ]);
    assert_eq!(coarse["incoming_res_deg"], 60.0);
    let own = |v: &serde_json::Value| v["fibers"][0]["fits"][0]["nrmse_own"].as_f64().unwrap();
    assert!(
        own(&coarse) >= own(&s) - 1e-9,
        "{} < {}",
        own(&coarse),
        own(&s)
    );
    // Kept mixtures: a second study reads them (the same figures, the first fit's seconds
    // included); other options, or a damaged file, are fitted again.
    let models = p("models");
    let study_kept = |more: &[&str]| {
        let mut args = vec!["dataset", "study", &ds, "-k", "2", "--models", &models];
        args.extend_from_slice(more);
        check::<reports::DatasetStudy>(&args)
    };
    let first = study_kept(&[]);
    assert_eq!(fit_free(&first), fit_free(&picked));
    let kept = std::path::Path::new(&models).join("polyester_dos1_seed1_k2.gmm");
    assert!(kept.is_file());
    assert_eq!(study_kept(&[])["fibers"], first["fibers"]);
    assert_eq!(
        fit_free(&study_kept(&["--incoming-res", "60"])),
        fit_free(&coarse)
    );
    std::fs::write(&kept, b"not a model").unwrap();
    assert_eq!(fit_free(&study_kept(&[])), fit_free(&picked));
    common::expect_input_error(
        &filum(&["dataset", "study", &ds, "-k", "2", "--incoming-res", "10"]),
        "--incoming-res 10: finer than the table's 30 degrees",
    );
    // The same two tables made apart (one seed per folder, as on two cluster nodes) and
    // studied as one dataset: the same figures, the seeds paired across the folders.
    let make_quietly = |seed: &str, dir: &str, noise: &str| {
        let mut args = make(seed, dir, noise);
        args.push("-q".into());
        assert!(filum(&strs(&args)).status.success());
    };
    let (a, b, c) = (p("node_a"), p("node_b"), p("node_c"));
    make_quietly("1", &a, "0.2");
    make_quietly("2", &b, "0.2");
    let joined = check::<reports::DatasetStudy>(&["dataset", "study", &a, &b, "-k", "2"]);
    let one = check::<reports::DatasetStudy>(&["dataset", "study", &ds, "-k", "2"]);
    assert_eq!(joined["more_dirs"][0], b.as_str());
    // Every figure but the fits' timings (the model files, bytes included, are reproducible).
    assert_eq!(fit_free(&joined), fit_free(&one));
    assert!(one.get("more_dirs").is_none());
    // A folder named twice, or one made with other settings, is refused.
    common::expect_input_error(
        &filum(&["dataset", "study", &a, &a, "-k", "2"]),
        "is also in",
    );
    // Each table names the build that made it; the folders verify against each other: the
    // same command made the same bytes, and a table the reference has but a folder lacks
    // fails the check (exit 2) with the report on stdout.
    assert!(made["tables"][0]["made_by"]
        .as_str()
        .unwrap()
        .starts_with(&format!("filum {}", env!("CARGO_PKG_VERSION"))));
    let reference = format!("{ds}/manifest.json");
    let v = check::<reports::DatasetVerify>(&["dataset", "verify", &ds, "--against", &reference]);
    assert_eq!(v["tables"][1]["identical"], true);
    let out = filum(&["dataset", "verify", &a, "--against", &reference, "--json"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr)
        .contains("1 of the reference's tables are not made here"));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["tables"][0]["identical"], true);
    assert_eq!(v["not_made"][0], "polyester_dos1_seed2.filum");
    make_quietly("2", &c, "0.25");
    common::expect_input_error(
        &filum(&["dataset", "study", &a, &c, "-k", "2"]),
        "made with other settings",
    );

    // Rendering and the benches.
    let scene = [
        "--scene",
        "one-fiber",
        "--bcsdf",
        &m,
        "--spp",
        "1",
        "--size",
        "16x8",
    ];
    check::<reports::Render>(&[&["render"][..], &scene, &["-o", &p("r.png")]].concat());
    check::<reports::RenderCompare>(&[
        "render",
        "compare",
        "--scene",
        "one-fiber",
        "--table",
        &t,
        "--model",
        &m,
        "--size",
        "16x8",
        "--target-rel-mse",
        "0.2",
        "--max-seconds",
        "1",
        "--reference-seconds",
        "0.5",
        "-o",
        &p("cmp"),
    ]);
    check::<reports::RenderBench>(&[&["bench", "render"][..], &scene].concat());
    check::<reports::SimBench>(&[
        "bench",
        "simulate",
        "--speed-res",
        "30",
        "--speed-samples",
        "20",
        "--res",
        "30",
        "--samples",
        "20",
        "--noise-samples",
        "20",
    ]);
    // The report of a folder without a demo (the demo's own is checked in cli.rs).
    std::fs::create_dir(p("empty")).unwrap();
    check::<reports::Report>(&["report", "--from", &p("empty"), "-o", &p("page")]);
}
