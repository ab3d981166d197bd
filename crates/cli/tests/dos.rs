//! `filum dos` end to end: a sweep, its study, interpolation of tables and models, a
//! recolourable record and its recolouring, and the refusals a user meets first.

mod common;
use common::{assert_keys, cmd, expect_input_error, filum, json};

#[test]
fn sweep_study_interpolate_and_recolour_work_together() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let sweep = json(&filum(&[
        "dos",
        "sweep",
        "--fiber",
        "polyester",
        "--dos-range",
        "0.2..4",
        "--count",
        "4",
        "--res",
        "30",
        "--samples",
        "300",
        "-o",
        &d("sweep"),
        "--json",
    ]));
    assert_eq!(sweep["dos"].as_array().unwrap().len(), 4);
    // A second sweep into the same folder would overwrite it: refused.
    expect_input_error(
        &cmd("dos sweep --fiber polyester --res 30 --samples 10 -o")
            .arg(&d("sweep"))
            .run(),
        "already holds a sweep",
    );
    let rec = json(
        &cmd("simulate --fiber polyester --res 30 --samples 600 --seed 9 --recolourable --json -o")
            .arg(&d("r.rcl"))
            .run(),
    );
    assert_eq!(rec["floats_per_cell"], 9);
    // The plots' folder is created if missing (the recipe in docs/recolour.md relies on it).
    let st = json(&filum(&[
        "dos",
        "study",
        &d("sweep"),
        "--recolourable",
        &d("r.rcl"),
        "--plot",
        &d("plots/study"),
        "--json",
    ]));
    assert!(std::path::Path::new(&d("plots/study")).is_dir());
    assert_keys(
        &st,
        &[
            "dos",
            "nrmse",
            "mean_nrmse_by_middle_anchor",
            "best_middle_anchor",
            "spaces",
        ],
    );
    assert_eq!(st["nrmse"].as_object().unwrap().len(), 2);
    assert!(st["recolourable"]["mean_nrmse"].as_f64().unwrap() > 0.0);
    assert!(std::path::Path::new(&d("plots/study/dos_study_mean.png")).is_file());

    // Interpolation at an anchor's DoS gives that anchor's values; out of range is refused.
    let a: Vec<String> = (0..4)
        .map(|i| d(&format!("sweep/dos_{i:02}.filum")))
        .collect();
    let dos1 = sweep["dos"][1].as_f64().unwrap().to_string();
    json(&filum(&[
        "dos",
        "interpolate",
        &a[0],
        &a[1],
        &a[3],
        "--dos",
        &dos1,
        "-o",
        &d("i.filum"),
        "--json",
    ]));
    let (x, y) = (
        filum_core::file::open_table(std::path::Path::new(&d("i.filum"))).unwrap(),
        filum_core::file::open_table(std::path::Path::new(&a[1])).unwrap(),
    );
    assert_eq!(x.values(), y.values());
    let interpolate = |x: &str, y: &str, dos: &str, out: &str| {
        filum(&["dos", "interpolate", x, y, "--dos", dos, "-o", out])
    };
    let j = d("j.filum");
    expect_input_error(
        &interpolate(&a[0], &a[1], "4", &j),
        "outside the anchors' range",
    );
    expect_input_error(
        &interpolate(&a[0], &a[0], "0.3", &j),
        "distinct depths of shade",
    );
    // The output may not be an anchor.
    expect_input_error(
        &interpolate(&a[0], &a[1], "0.3", &a[1]),
        "would destroy the input",
    );

    // Models: fit two anchors, blend them (the union keeps both sets of lobes).
    for i in [0, 1] {
        json(&filum(&[
            "fit",
            &a[i],
            "-k",
            "2",
            "--max-iter",
            "10",
            "-o",
            &d(&format!("m{i}.gmm")),
            "--json",
        ]));
    }
    let mid = (sweep["dos"][0].as_f64().unwrap() + sweep["dos"][1].as_f64().unwrap()) / 2.0;
    let m = json(&filum(&[
        "dos",
        "interpolate",
        &d("m0.gmm"),
        &d("m1.gmm"),
        "--dos",
        &mid.to_string(),
        "--space",
        "transmittance",
        "-o",
        &d("mid.gmm"),
        "--json",
    ]));
    assert_eq!(
        (m["kind"].as_str(), m["components"].as_u64()),
        (Some("model"), Some(4))
    );
    expect_input_error(
        &filum(&[
            "dos",
            "interpolate",
            &d("m0.gmm"),
            &d("m1.gmm"),
            "--dos",
            "0.3",
            "--space",
            "log",
            "-o",
            &d("x.gmm"),
        ]),
        "not a mixture",
    );

    // A family of mixtures from the record, measured on the sweep.
    let fam = json(&filum(&[
        "dos",
        "family",
        &d("r.rcl"),
        "--anchors",
        "0.2,1,4",
        "-k",
        "2",
        "-o",
        &d("fam"),
        "--json",
    ]));
    assert_eq!(fam["models"].as_array().unwrap().len(), 3);
    let st = json(&filum(&[
        "dos",
        "study",
        &d("sweep"),
        "--family",
        &d("fam"),
        "--fresh-fits",
        "--json",
    ]));
    let (fe, ff) = (&st["family"]["nrmse"], &st["family"]["fresh_fit_nrmse"]);
    assert_eq!(
        (fe.as_array().unwrap().len(), ff.as_array().unwrap().len()),
        (4, 4)
    );
    expect_input_error(
        &filum(&[
            "dos",
            "family",
            &d("r.rcl"),
            "--anchors",
            "1",
            "-o",
            &d("fam2"),
        ]),
        "at least two",
    );

    // Recolouring: any DoS and another dye; a table is not a record.
    let r = json(&filum(&[
        "dos",
        "recolour",
        &d("r.rcl"),
        "--dos",
        "2.5",
        "--epsilon",
        "0.01,0.02,0.05",
        "-o",
        &d("rc.filum"),
        "--json",
    ]));
    assert!(r["albedo"]["mean"].as_f64().unwrap() < 1.0);
    // A table recoloured from a reciprocal record is reciprocal by construction too, and
    // `check` says so.
    let c = json(&filum(&["check", &d("rc.filum"), "--json"]));
    assert_eq!(c["reciprocal_estimates"], true);
    expect_input_error(
        &filum(&["dos", "recolour", &a[0], "--dos", "1", "-o", &d("t.filum")]),
        "not a recolourable record",
    );
    expect_input_error(
        &filum(&[
            "dos",
            "recolour",
            &d("r.rcl"),
            "--dos",
            "-1",
            "-o",
            &d("t.filum"),
        ]),
        "--dos -1",
    );
    // `info` describes a record: its fiber, bins, and the clear fiber's albedo, which keeps
    // the books of a white furnace: without absorption only paths stopped at the event cap
    // lose energy, so albedo + energy_lost = 1. The record took reciprocal estimates (the
    // default), so that holds in expectation: on the mean within the noise, each cell near 1.
    let info = json(&filum(&["info", &d("r.rcl"), "--json"]));
    assert_eq!(info["kind"], "recolourable");
    assert_eq!(info["length_edges_um"].as_array().unwrap().len() + 1, 4);
    let (mean, lost) = (
        info["clear_albedo"]["mean"].as_f64().unwrap(),
        info["simulation"]["energy_lost"].as_f64().unwrap(),
    );
    assert!((mean + lost - 1.0).abs() < 2e-3, "{info}");
    let (min, max) = (
        info["clear_albedo"]["min"].as_f64().unwrap(),
        info["clear_albedo"]["max"].as_f64().unwrap(),
    );
    assert!(min > 0.9 && max < 1.1, "{info}");
    expect_input_error(
        &cmd("simulate --fiber polyester --res 30 --samples 10 --dos 1 --recolourable -o")
            .arg(&d("q.rcl"))
            .run(),
        "clear fiber",
    );
}

#[test]
fn a_sweep_takes_the_path_sampler_and_records_it() {
    let dir = tempfile::tempdir().unwrap();
    for sampler in ["sobol", "random"] {
        let out = dir.path().join(sampler);
        let out = out.to_str().unwrap();
        json(&filum(&[
            "dos",
            "sweep",
            "--fiber",
            "polyester",
            "--count",
            "2",
            "--res",
            "30",
            "--samples",
            "20",
            "--sampler",
            sampler,
            "-o",
            out,
            "--json",
        ]));
        for i in 0..2 {
            let table = format!("{out}/dos_{i:02}.filum");
            let info = json(&filum(&["info", &table, "--json"]));
            assert_eq!(info["metadata"]["source"]["params"]["sampler"], sampler);
        }
    }
    expect_input_error(
        &cmd("dos sweep --fiber polyester --sampler halton -o x").run(),
        "halton",
    );
}
