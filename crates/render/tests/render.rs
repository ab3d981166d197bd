//! The renderer's physics: the white furnace (one fiber and a patch with multiple scattering,
//! every strategy), and the strategies converging to the same image pixel by pixel.

use filum_compress::{fit_table, FitOptions};
use filum_core::file::write_table;
use filum_core::{Grid, Source, Table, TableMeta};
use filum_render::scene::SceneSource;
use filum_render::{render, BuildOptions, RenderOptions, Scene, SceneFile, Settings, Strategy};
use glam::DVec3;
use std::f64::consts::PI;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// A lossless, reciprocal fiber of projected width `w(p)`: `f(wi, wo) = w(p_o) sin t_o / Z`
/// with `Z = integral w(p) sin t dw = (pi / 2) integral w(p) dp` integrates to 1 over `wo` for
/// every `wi` and satisfies `f(wi, wo) w(p_i) sin t_i = f(wo, wi) w(p_o) sin t_o`. Cell
/// averages: `w_j (mean of sin t over the row) / Z`. `None`: circular (`w = 1`,
/// `f = sin t_o / pi^2`).
fn lossless_table(res: f64) -> Table {
    lossless_table_with_width(res, None)
}

fn lossless_table_with_width(res: f64, width: Option<fn(f64) -> f64>) -> Table {
    let grid = Grid::from_res_deg(res).unwrap();
    let w: Vec<f64> = (0..grid.n_phi)
        .map(|j| {
            let (a, b) = grid.phi_bounds(j);
            // The cell average by a fine midpoint rule.
            (0..64)
                .map(|k| width.map_or(1.0, |f| f(a + (b - a) * (k as f64 + 0.5) / 64.0)))
                .sum::<f64>()
                / 64.0
        })
        .collect();
    let z = 0.5 * PI * w.iter().sum::<f64>() * grid.dphi();
    let mut meta = TableMeta::rgb(
        grid,
        Source {
            kind: "test".into(),
            model: "sin-kernel".into(),
            params: serde_json::Value::Null,
        },
    );
    if width.is_some() {
        meta.projected_width = Some(w.clone());
    }
    Table::from_fn(
        meta,
        |_, _, out| {
            for (k, v) in out.iter_mut().enumerate() {
                let row = k / 3 / grid.n_phi;
                let col = (k / 3) % grid.n_phi;
                // The mean of sin t over a row, weighted by solid angle as a cell average is.
                let (a, b) = grid.theta_bounds(row);
                let mean_sin = (0.5 * (b - a) - 0.25 * ((2.0 * b).sin() - (2.0 * a).sin()))
                    / (a.cos() - b.cos());
                *v = (w[col] * mean_sin / z) as f32;
            }
        },
        &|_| {},
    )
    .unwrap()
}

/// A peaked analytic fiber tabulated (absorbing, so that colours differ).
fn chiang_table(res: f64) -> Table {
    let fib = filum_simulate::ChiangFiber::new(filum_simulate::ChiangParams {
        beta_m: 0.3,
        beta_n: 0.4,
        sigma_a: [0.1, 0.4, 0.9],
        ..Default::default()
    })
    .unwrap();
    fib.table(res).unwrap()
}

/// A 4-component mixture of `table` with nodes every `incoming_res` degrees, written to `path`.
fn fit_into(table: &Table, incoming_res: f64, path: &Path) -> std::path::PathBuf {
    let (model, _) = fit_table(
        table,
        &FitOptions {
            components: 4,
            incoming_res: Some(incoming_res),
            ..Default::default()
        },
        &|_| {},
    )
    .unwrap();
    filum_compress::file::write_model(path, &model).unwrap();
    path.to_path_buf()
}

fn scene_text(geometry: &str, lights: &str, size: (usize, usize)) -> String {
    format!(
        r#"
[camera]
position = [0.0, -500.0, 400.0]
look_at = [0.0, 0.0, 0.0]
fov_deg = 30.0
width = {}
height = {}
{lights}
{geometry}
"#,
        size.0, size.1
    )
}

const PATCH: &str = r#"
[cloth]
weave = "plain"
warp_yarns = 2
weft_yarns = 2
spacing_um = 120.0
crimp_um = 15.0
seed = 3
[warp]
plies = 2
ply_radius_um = 22.0
ply_twist_pitch_um = 300.0
fibers_per_ply = 14
fiber_twist_pitch_um = 200.0
fiber_diameter_um = 8.0
segment_length_um = 12.0
[material.warp]
bcsdf = "unused"
"#;

const FIBER: &str = r#"
[fiber]
length_um = 300.0
diameter_um = 60.0
turns = 1.0
[material.fiber]
bcsdf = "unused"
"#;

const WHITE: &str = r#"
[[light]]
kind = "environment"
radiance = [1.0, 1.0, 1.0]
"#;

const LIT: &str = r#"
[[light]]
kind = "environment"
radiance = [0.2, 0.25, 0.3]
[[light]]
kind = "sphere"
center = [300.0, -300.0, 600.0]
radius = 120.0
radiance = [20.0, 20.0, 20.0]
"#;

fn build(text: &str, bcsdf: &Path) -> Scene {
    let src = SceneSource {
        name: "test".into(),
        dir: ".".into(),
    };
    let file = SceneFile::parse(text, &src).unwrap();
    Scene::build(
        &file,
        &src,
        &BuildOptions {
            bcsdf: Some(bcsdf.to_path_buf()),
            ..Default::default()
        },
    )
    .unwrap()
}

fn run(scene: &Scene, strategy: Strategy, mis: bool, spp: u32) -> filum_render::film::Film {
    let opts = RenderOptions {
        settings: Settings {
            strategy,
            mis,
            max_depth: 64,
        },
        spp: Some(spp),
        seconds: None,
        seed: 11,
    };
    render(scene, &opts, &AtomicBool::new(false), &|_, _| {})
        .unwrap()
        .0
}

/// Every pixel within `z` standard errors of `want`, and the mean over pixels within
/// `z` standard errors of the mean.
fn assert_furnace(film: &filum_render::film::Film, what: &str) {
    let mean = film.mean();
    let var = film.variance_of_mean();
    let (mut worst, mut sum, mut sum_var) = (0.0f64, 0.0, 0.0);
    for (m, v) in mean.iter().zip(&var) {
        for c in 0..3 {
            let se = v[c].sqrt().max(1e-6);
            worst = worst.max((m[c] - 1.0).abs() / se);
            sum += m[c];
            sum_var += v[c];
        }
    }
    let n = (3 * mean.len()) as f64;
    let grand = sum / n;
    let grand_se = (sum_var / (n * n)).sqrt().max(1e-9);
    assert!(
        (grand - 1.0).abs() < 5.0 * grand_se + 1e-4,
        "{what}: mean radiance {grand} +- {grand_se}, want 1"
    );
    assert!(
        worst < 6.0,
        "{what}: a pixel is {worst:.1} standard errors from 1"
    );
}

#[test]
fn white_furnace_for_one_fiber_and_a_patch_with_every_sampler() {
    let dir = tempfile::tempdir().unwrap();
    let table = lossless_table(10.0);
    let tpath = dir.path().join("lossless.filum");
    write_table(&tpath, &table).unwrap();
    let mpath = fit_into(&table, 30.0, &dir.path().join("lossless.gmm"));
    for (geometry, name) in [(FIBER, "one fiber"), (PATCH, "patch")] {
        let text = scene_text(geometry, WHITE, (24, 16));
        for (path, kind) in [(&tpath, "table"), (&mpath, "gmm")] {
            let scene = build(&text, path);
            assert!(scene.stats.segments > 0);
            for (strategy, mis) in [
                (Strategy::Uniform, false),
                (Strategy::Uniform, true),
                (Strategy::Bcsdf, false),
                (Strategy::Bcsdf, true),
            ] {
                let film = run(&scene, strategy, mis, 32);
                assert_furnace(&film, &format!("{name}, {kind}, {strategy:?}, mis {mis}"));
            }
        }
    }
}

#[test]
fn white_furnace_for_a_flat_fiber_seen_through_its_round_proxy() {
    // A fiber 1.6 times wider from one side than from the other: rays that meet the round
    // proxy beside the real outline pass, shadow rays are attenuated; the furnace holds.
    let dir = tempfile::tempdir().unwrap();
    let table = lossless_table_with_width(10.0, Some(|p: f64| 1.0 + 0.6 * (2.0 * p).cos().abs()));
    let tpath = dir.path().join("flat.filum");
    write_table(&tpath, &table).unwrap();
    for (geometry, name) in [(FIBER, "one flat fiber"), (PATCH, "flat-fiber patch")] {
        let scene = build(&scene_text(geometry, WHITE, (24, 16)), &tpath);
        assert!(!scene.materials[0].round);
        for (strategy, mis) in [
            (Strategy::Uniform, true),
            (Strategy::Bcsdf, false),
            (Strategy::Bcsdf, true),
        ] {
            // 128 spp: shadow rays through flat fibers end by Russian roulette, whose rare
            // survivors make 32 samples too few for a pixel's own variance estimate.
            let film = run(&scene, strategy, mis, 128);
            assert_furnace(&film, &format!("{name}, {strategy:?}, mis {mis}"));
        }
    }
}

/// A black fiber (f = 0) with a step projected width: 1.6 from azimuths in [0, 90) and
/// [180, 270) degrees, 0.8 elsewhere.
fn black_table(res: f64, flat: bool) -> Table {
    let grid = Grid::from_res_deg(res).unwrap();
    let mut meta = TableMeta::rgb(
        grid,
        Source {
            kind: "test".into(),
            model: "black".into(),
            params: serde_json::Value::Null,
        },
    );
    if flat {
        meta.projected_width = Some(
            (0..grid.n_phi)
                .map(|j| {
                    if (j * 4 / grid.n_phi).is_multiple_of(2) {
                        1.6
                    } else {
                        0.8
                    }
                })
                .collect(),
        );
    }
    Table::from_fn(meta, |_, _, out| out.fill(0.0), &|_| {}).unwrap()
}

#[test]
fn a_flat_fiber_covers_its_projected_width_of_the_proxy() {
    // Seen from azimuth ~141 degrees (width 0.8 of the proxy's 1.6), a black fiber hides half
    // of what its round proxy hides: pixel by pixel, 1 - L_flat = (1 - L_round) / 2.
    let dir = tempfile::tempdir().unwrap();
    let (flat, round) = (
        dir.path().join("flat.filum"),
        dir.path().join("round.filum"),
    );
    write_table(&flat, &black_table(10.0, true)).unwrap();
    write_table(&round, &black_table(10.0, false)).unwrap();
    let fiber = FIBER.replace("turns = 1.0", "turns = 0.0");
    let text = scene_text(&fiber, WHITE, (32, 20));
    let s_flat = build(&text, &flat);
    let s_round = build(
        &text.replace("diameter_um = 60.0", "diameter_um = 96.0"),
        &round,
    );
    // Same proxy: the flat fiber's is 60 * 1.6 = 96 um wide.
    assert_eq!(s_flat.segment(0).radius, s_round.segment(0).radius);
    let (a, b) = (
        run(&s_flat, Strategy::Bcsdf, true, 256),
        run(&s_round, Strategy::Bcsdf, true, 256),
    );
    let (ma, va, mb) = (a.mean(), a.variance_of_mean(), b.mean());
    let mut covered = 0;
    for k in 0..ma.len() {
        let want = 1.0 - 0.5 * (1.0 - mb[k].x);
        let se = va[k].x.sqrt().max(1e-3);
        assert!(
            (ma[k].x - want).abs() < 6.0 * se,
            "pixel {k}: {} vs {want} +- {se}",
            ma[k].x
        );
        covered += (mb[k].x < 0.5) as usize;
    }
    assert!(covered > 20, "the fiber covers only {covered} pixels");
}

/// Per-pixel agreement of two renders of one scene. `z` is each pixel's difference in units
/// of the two renders' combined standard error. For unbiased renders the median of `z^2` is
/// that of chi-square with one degree of freedom (0.455) and large `|z|` are rare; the median
/// is used because per-pixel variance estimates from rare light hits are heavy-tailed. The
/// image means must agree within their standard error too.
fn assert_same_image(a: &filum_render::film::Film, b: &filum_render::film::Film, what: &str) {
    let (ma, va) = (a.mean(), a.variance_of_mean());
    let (mb, vb) = (b.mean(), b.variance_of_mean());
    let mut z2 = Vec::new();
    let (mut da, mut var_sum) = (0.0, 0.0);
    for k in 0..ma.len() {
        for c in 0..3 {
            let var = va[k][c] + vb[k][c];
            da += ma[k][c] - mb[k][c];
            var_sum += var;
            if var > 1e-12 {
                z2.push((ma[k][c] - mb[k][c]).powi(2) / var);
            } else {
                assert!(
                    (ma[k][c] - mb[k][c]).abs() < 1e-4,
                    "{what}: pixel {k} differs noiselessly"
                );
            }
        }
    }
    assert!(z2.len() > 100, "{what}: only {} noisy pixels", z2.len());
    z2.sort_by(f64::total_cmp);
    let median = z2[z2.len() / 2];
    let extreme = z2.iter().filter(|&&v| v > 16.0).count() as f64 / z2.len() as f64;
    let n = z2.len() as f64;
    let z_mean = (da / n) / (var_sum.sqrt() / n);
    eprintln!("{what}: z_mean {z_mean:.2} median z^2 {median:.3} beyond 4 sigma {extreme:.4}");
    assert!(
        median > 0.25 && median < 0.8,
        "{what}: median z^2 = {median:.3} (0.455 expected)"
    );
    assert!(
        extreme < 0.03,
        "{what}: {:.1}% of pixels beyond 4 standard errors",
        100.0 * extreme
    );
    assert!(
        z_mean.abs() < 5.0,
        "{what}: image means differ by {z_mean:.1} standard errors"
    );
}

#[test]
fn strategies_converge_to_the_same_image() {
    let dir = tempfile::tempdir().unwrap();
    let table = chiang_table(10.0);
    let tpath = dir.path().join("chiang.filum");
    write_table(&tpath, &table).unwrap();
    let mpath = fit_into(&table, 20.0, &dir.path().join("chiang.gmm"));
    let text = scene_text(PATCH, LIT, (20, 14));
    for path in [&tpath, &mpath] {
        let scene = build(&text, path);
        // The reference samples the BCSDF without light sampling: it finds the sphere light
        // only by its sampled directions, so none of the light-sampling code (shadow rays,
        // their Russian roulette, MIS weights) is in it, and it is checked against them.
        // Uniform sampling's rare large samples (a direction in a peaked lobe) make its
        // mean and its variance estimate fall short at a few hundred spp: it gets more.
        let reference = run(&scene, Strategy::Bcsdf, false, 2048);
        for (strategy, mis, spp) in [
            (Strategy::Uniform, false, 2048),
            (Strategy::Uniform, true, 2048),
            (Strategy::Bcsdf, true, 512),
        ] {
            let film = run(&scene, strategy, mis, spp);
            assert_same_image(
                &reference,
                &film,
                &format!(
                    "{}: {strategy:?} mis {mis} vs BCSDF sampling without MIS",
                    path.display()
                ),
            );
        }
    }
}

/// A black sphere light between the fiber and a sixth of the sky.
const SHADE: &str = r#"
[[light]]
kind = "environment"
radiance = [1.0, 1.0, 1.0]
[[light]]
kind = "sphere"
center = [0.0, 300.0, 500.0]
radius = 400.0
radiance = [0.0, 0.0, 0.0]
"#;

#[test]
fn an_emitter_hides_what_lies_behind_it_from_light_sampling() {
    // A ray that hits an emitter ends there, so a light sample of the environment behind a
    // (here black) sphere light must be blocked by it: light sampling with MIS must agree
    // with BCSDF sampling alone, which meets only the emitter.
    let dir = tempfile::tempdir().unwrap();
    let tpath = dir.path().join("lossless.filum");
    write_table(&tpath, &lossless_table(10.0)).unwrap();
    let scene = build(&scene_text(FIBER, SHADE, (24, 16)), &tpath);
    let reference = run(&scene, Strategy::Bcsdf, false, 1024);
    for strategy in [Strategy::Bcsdf, Strategy::Uniform] {
        let film = run(&scene, strategy, true, 512);
        assert_same_image(
            &reference,
            &film,
            &format!("{strategy:?} with MIS vs BCSDF sampling alone"),
        );
    }
}

#[test]
fn images_do_not_depend_on_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let tpath = dir.path().join("t.filum");
    write_table(&tpath, &chiang_table(30.0)).unwrap();
    let scene = build(&scene_text(PATCH, LIT, (12, 8)), &tpath);
    let a = run(&scene, Strategy::Bcsdf, true, 4);
    let b = filum_testing::on_threads(1, || run(&scene, Strategy::Bcsdf, true, 4));
    let (ma, mb): (Vec<DVec3>, Vec<DVec3>) = (a.mean(), b.mean());
    assert_eq!(ma, mb);
}

/// A family of two polyester mixtures (DoS 0.5 and 3) fitted to tables recoloured from one
/// small recolourable record, written into `dir/family`.
fn small_family(dir: &Path) -> std::path::PathBuf {
    use filum_recolour::family::DosFamily;
    use filum_recolour::recolourable::{self, Settings};
    let fiber = filum_simulate::fiber::preset("polyester").unwrap();
    let s = Settings {
        tracing: filum_simulate::job::Tracing::preferred(
            &fiber,
            Grid::from_res_deg(20.0).unwrap(),
            400,
            2,
            true,
        )
        .unwrap(),
        bins: 4,
    };
    let (rec, _) = recolourable::simulate(&fiber, &s, &|_| {}, None).unwrap();
    let opts = FitOptions {
        components: 3,
        max_iter: 30,
        ..Default::default()
    };
    let (fam, secs) = DosFamily::fit(&rec, &[0.5, 3.0], None, &opts, &|_| {}).unwrap();
    let out = dir.join("family");
    fam.write(&out, "polyester", &secs).unwrap();
    out
}

fn build_in(text: &str, dir: &Path) -> filum_core::Result<Scene> {
    let src = SceneSource {
        name: "test".into(),
        dir: dir.to_path_buf(),
    };
    let file = SceneFile::parse(text, &src)?;
    Scene::build(&file, &src, &BuildOptions::default())
}

#[test]
fn a_dyed_fiber_at_an_anchor_dos_renders_as_that_anchor_and_stripes_mix_both() {
    let dir = tempfile::tempdir().unwrap();
    small_family(dir.path());
    let fiber = |material: &str| {
        format!("[fiber]\nlength_um = 300.0\ndiameter_um = 60.0\n[material.fiber]\n{material}\n")
    };
    let scene = |material: &str| {
        build_in(&scene_text(&fiber(material), LIT, (48, 32)), dir.path()).unwrap()
    };
    let at_anchor = run(
        &scene("bcsdf = \"family\"\ndos = 3.0"),
        Strategy::Bcsdf,
        true,
        64,
    );
    let anchor = run(
        &scene("bcsdf = \"family/anchor_01.gmm\""),
        Strategy::Bcsdf,
        true,
        64,
    );
    let light = run(
        &scene("bcsdf = \"family/anchor_00.gmm\""),
        Strategy::Bcsdf,
        true,
        64,
    );
    // Same seed, same paths: the blend at t = 0 is the anchor itself up to rounding.
    let (a, b) = (at_anchor.mean(), anchor.mean());
    let worst = a
        .iter()
        .zip(&b)
        .flat_map(|(p, q)| (0..3).map(move |c| (p[c] - q[c]).abs() / (q[c].abs() + 1e-3)))
        .fold(0.0f64, f64::max);
    assert!(worst < 1e-3, "dyed at DoS 3 vs the DoS 3 anchor: {worst}");
    // Stripes of the two anchor DoS across x, 400 um wide: x in [-400, 0) is the second
    // stripe (DoS 0.5, light), x in [0, 400) the first (DoS 3, dark); the camera looks along
    // +y, so x < 0 is the left half of the image.
    let striped = run(
        &scene("bcsdf = \"family\"\ndos_stripes = { width_um = 400.0, dos = [3.0, 0.5] }"),
        Strategy::Bcsdf,
        true,
        64,
    );
    let (s, l, d) = (striped.mean(), light.mean(), anchor.mean());
    let half = |img: &[DVec3], right: bool| -> f64 {
        img.iter()
            .enumerate()
            .filter(|(k, _)| ((k % 48) >= 24) == right)
            .map(|(_, p)| p.y)
            .sum()
    };
    let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1e-9);
    assert!(
        rel(half(&s, false), half(&l, false)) < 0.01 && rel(half(&s, true), half(&d, true)) < 0.01,
        "stripes: left {} vs light {}, right {} vs dark {}",
        half(&s, false),
        half(&l, false),
        half(&s, true),
        half(&d, true)
    );
    assert!(
        half(&l, true) > 1.05 * half(&d, true),
        "the dark anchor is not darker"
    );
}

#[test]
fn dyed_materials_are_checked_against_their_family() {
    let dir = tempfile::tempdir().unwrap();
    small_family(dir.path());
    let err = |material: &str| {
        let text = scene_text(
            &format!(
                "[fiber]\nlength_um = 300.0\ndiameter_um = 60.0\n[material.fiber]\n{material}\n"
            ),
            LIT,
            (8, 8),
        );
        build_in(&text, dir.path())
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    assert!(err("bcsdf = \"family\"").contains("give the yarn's dos"));
    assert!(err("bcsdf = \"family\"\ndos = 9.0").contains("outside the family's anchors 0.5..3"));
    assert!(err("bcsdf = \"family/anchor_00.gmm\"\ndos = 1.0").contains("not a family"));
    assert!(err("bcsdf = \"chiang\"\ndos = 1.0").contains("needs a family"));
    assert!(err("bcsdf = \"family\"\ndos_texture = \"x.png\"").contains("dos_range"));
    // An inline analytic fiber's mistakes name the material too.
    for (chiang, needle) in [
        ("{ beta_n = 1e-6 }", "material.fiber.chiang: beta_n = 1e-6"),
        ("{ eta = 0.5 }", "material.fiber.chiang.eta = 0.5"),
    ] {
        let e = err(&format!("bcsdf = \"chiang\"\nchiang = {chiang}"));
        assert!(e.contains(needle), "{e}");
    }
}
