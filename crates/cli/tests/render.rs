//! End-to-end tests of `filum render` and `filum scenes`: the JSON report, the images, and
//! bad scenes and BCSDF files refused with exit status 2 before any work.

mod common;
use common::{assert_keys, cmd, expect_input_error, filum, json, names};

#[test]
fn scenes_list_print_and_check() {
    let out = filum(&["scenes", "--json"]);
    let v = json(&out);
    let names = names(&v["scenes"]);
    assert!(names.contains(&"cotton-patch") && names.contains(&"one-fiber"));
    // The printed TOML is a valid scene file.
    let dir = tempfile::tempdir().unwrap();
    let toml = filum(&["scenes", "cotton-patch", "--toml"]);
    assert!(toml.status.success());
    let p = dir.path().join("mine.toml");
    std::fs::write(&p, &toml.stdout).unwrap();
    let v = json(&filum(&["scenes", p.to_str().unwrap(), "--json"]));
    assert!(v["segments_estimate"].as_u64().unwrap() > 300_000, "{v}");
}

#[test]
fn renders_one_fiber_with_a_table_and_reports_its_figures() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("t.filum");
    let t = t.to_str().unwrap();
    assert!(
        filum(&["tabulate", "--res", "30", "--sigma-a", "0.2,0.5,1", "-o", t])
            .status
            .success()
    );
    let img = dir.path().join("img.exr");
    let v = json(&filum(&[
        "render",
        "--scene",
        "one-fiber",
        "--bcsdf",
        t,
        "--sampler",
        "table",
        "--spp",
        "2",
        "--size",
        "32x16",
        "-o",
        img.to_str().unwrap(),
        "--json",
    ]));
    assert_keys(
        &v,
        &[
            "seconds",
            "spp",
            "rays",
            "mrays_per_s",
            "segments",
            "bvh_build_seconds",
            "peak_memory_bytes",
            "bcsdf_memory_bytes",
            "mean_radiance",
        ],
    );
    assert_eq!(v["spp"], 2);
    assert_eq!(v["segments"], 64);
    assert!(v["rays"].as_u64().unwrap() >= 2 * 32 * 16);
    assert!(img.exists() && dir.path().join("img.png").exists());
    // The PNG is a 32x16 image.
    let png = std::fs::read(dir.path().join("img.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 32);
}

#[test]
fn bad_scenes_and_bcsdf_files_exit_2_with_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("x.png");
    let o = o.to_str().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let base = String::from_utf8(filum(&["scenes", "one-fiber", "--toml"]).stdout).unwrap();
    // Scene files, each with one field wrong, and the message naming it.
    let fields = [
        (
            "fov.toml",
            "fov_deg = 30.0",
            "fov_deg = -3.0",
            "camera.fov_deg",
        ),
        ("unk.toml", "[fiber]", "[fiber]\ncolour = 3", "colour"),
        (
            "neg.toml",
            "radius = 150.0",
            "radius = -1.0",
            "light[1].radius",
        ),
        ("ch.toml", "beta_m = 0.2", "beta_m = 7.0", "beta_m"),
    ];
    let mut cases: Vec<(String, &str)> = fields
        .iter()
        .map(|(name, from, to, needle)| (write(name, &base.replace(from, to)), *needle))
        .collect();
    cases.push((write("bin.toml", "\u{0}\u{1}binary"), "bin.toml"));
    cases.push(("no-such-scene".into(), "built-in"));
    for (scene, needle) in cases {
        expect_input_error(
            &filum(&["render", "--scene", &scene, "--spp", "1", "-o", o]),
            needle,
        );
    }
    // BCSDF files: missing, damaged, a shard; a table given to the gmm sampler.
    let render = |bcsdf: &str, more: &[&str]| {
        let args = [
            "render",
            "--scene",
            "one-fiber",
            "--bcsdf",
            bcsdf,
            "--spp",
            "1",
        ];
        filum(&[&args[..], more, &["-o", o]].concat())
    };
    let missing = dir.path().join("nope.filum");
    let missing = missing.to_str().unwrap();
    expect_input_error(&render(missing, &[]), "nope.filum");
    let junk = write("junk.filum", "not a table at all");
    expect_input_error(&render(&junk, &[]), "junk.filum");
    let shard = dir.path().join("part");
    let shard = shard.to_str().unwrap();
    let sim = cmd("simulate --fiber polyester --dos 0 --res 30 --samples 50 --shard 0/4 -o");
    assert!(sim.arg(shard).run().status.success());
    expect_input_error(&render(shard, &[]), "shard");
    let t = dir.path().join("t.filum");
    assert!(
        filum(&["tabulate", "--res", "30", "-o", t.to_str().unwrap()])
            .status
            .success()
    );
    expect_input_error(
        &render(t.to_str().unwrap(), &["--sampler", "gmm"]),
        "--sampler gmm",
    );
    expect_input_error(
        &filum(&["render", "--scene", "one-fiber", "-o", o]),
        "--spp",
    );
    expect_input_error(
        &filum(&[
            "render",
            "--scene",
            "one-fiber",
            "--spp",
            "1",
            "-o",
            "x.jpg",
        ]),
        ".exr",
    );
    expect_input_error(
        &filum(&[
            "render",
            "--scene",
            "one-fiber",
            "--bcsdf",
            t.to_str().unwrap(),
            "--spp",
            "1",
            "-o",
            t.to_str().unwrap(),
        ]),
        ".exr",
    );
    assert!(
        !std::path::Path::new(o).exists(),
        "nothing written on refusal"
    );
}

#[test]
fn render_compare_reports_consistent_ratios_and_writes_the_figure() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("t.filum");
    let m = dir.path().join("t.gmm");
    let (t, m) = (t.to_str().unwrap(), m.to_str().unwrap());
    assert!(
        filum(&["tabulate", "--res", "15", "--sigma-a", "0.2,0.5,1", "-o", t])
            .status
            .success()
    );
    assert!(filum(&["fit", t, "-k", "4", "-o", m]).status.success());
    let out = dir.path().join("cmp");
    let v = json(&filum(&[
        "render",
        "compare",
        "--scene",
        "one-fiber",
        "--table",
        t,
        "--model",
        m,
        "--size",
        "24x12",
        "--target-rel-mse",
        "0.05",
        "--max-seconds",
        "3",
        "--reference-seconds",
        "1.5",
        "-o",
        out.to_str().unwrap(),
        "--json",
    ]));
    assert_keys(
        &v,
        &[
            "target_rel_mse",
            "references",
            "model_rel_mse",
            "strategies",
            "figure",
            "peak_memory_bytes",
        ],
    );
    let s = v["strategies"].as_array().unwrap();
    let names: Vec<&str> = s.iter().map(|x| x["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["uniform", "table", "gmm"]);
    for x in s {
        assert_keys(
            x,
            &[
                "seconds",
                "spp",
                "rel_mse",
                "reached",
                "bcsdf_bytes",
                "ns_per_path",
                "ns_per_bounce",
                "bounces_per_path",
            ],
        );
        // A strategy stops at the target or at the cap.
        let reached = x["reached"].as_bool().unwrap();
        assert_eq!(reached, x["rel_mse"].as_f64().unwrap() <= 0.05, "{x}");
    }
    let secs = |k: usize| s[k]["seconds"].as_f64().unwrap();
    for (key, k) in [("speedup_gmm_vs_uniform", 0), ("speedup_gmm_vs_table", 1)] {
        if s[2]["reached"].as_bool().unwrap() {
            let r = &v[key];
            let want = secs(k) / secs(2);
            assert!(
                (r["value"].as_f64().unwrap() - want).abs() <= 1e-9 * want,
                "{key}: {r} vs {want}"
            );
            assert_eq!(
                r["lower_bound"].as_bool().unwrap(),
                !s[k]["reached"].as_bool().unwrap()
            );
        } else {
            assert!(v[key].is_null());
        }
    }
    assert!(s[2]["bcsdf_bytes"].as_u64().unwrap() < s[1]["bcsdf_bytes"].as_u64().unwrap());
    assert!(out.join("figure1.png").exists() && out.join("gmm.exr").exists());
    // A table given as the model is refused before any work.
    let err = cmd("render compare --scene one-fiber --table")
        .arg(t)
        .arg("--model")
        .arg(t)
        .arg("-o")
        .arg(out.to_str().unwrap())
        .run();
    expect_input_error(&err, "--model");
}
