//! Speed of the renderer, measured side by side in one run: closest-hit throughput of the
//! BVH alone (camera rays, and rays leaving fibers in uniform directions), and whole renders
//! per strategy with their cost per ray and per path.

use crate::integrator::{Settings, Strategy};
use crate::render::{render, RenderOptions};
use crate::scene::Scene;
use filum_core::Result;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// Throughput of closest-hit queries.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct RayFigures {
    /// Rays traced.
    pub rays: u64,
    /// Fraction that hit a fiber.
    pub hit_fraction: f64,
    /// Millions of rays per second, all threads.
    pub mrays_per_s: f64,
}

/// One strategy's render.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct StrategyFigures {
    /// What was measured (`uniform`, `bcsdf`, with or without MIS).
    pub name: String,
    /// Samples per pixel.
    pub spp: u32,
    /// Seconds.
    pub seconds: f64,
    /// Rays traced.
    pub rays: u64,
    /// Millions of rays per second with shading.
    pub mrays_per_s: f64,
    /// Nanoseconds per camera path (all threads together).
    pub ns_per_path: f64,
    /// Nanoseconds per scattering event, the path's rays included (all threads together).
    pub ns_per_bounce: f64,
}

/// Closest-hit throughput for every pixel's central camera ray, then for one ray leaving
/// each hit fiber's axis in a uniform direction (ignoring its own neighbourhood, as the
/// integrator's bounces do).
pub fn rays(scene: &Scene) -> (RayFigures, RayFigures) {
    let cam = scene.camera;
    let (w, h) = (cam.width, cam.height);
    let t0 = Instant::now();
    let hits: Vec<Option<crate::bvh::Hit>> = (0..w * h)
        .into_par_iter()
        .map(|k| {
            let (o, d) = cam.ray((k % w) as f64 + 0.5, (k / w) as f64 + 0.5);
            scene
                .bvh
                .intersect(o.as_vec3(), d.as_vec3(), 0.0, f32::INFINITY, |_| false)
        })
        .collect();
    let s0 = t0.elapsed().as_secs_f64();
    let n_hit = hits.iter().filter(|h| h.is_some()).count();
    let origins: Vec<_> = hits.iter().flatten().copied().collect();
    let t1 = Instant::now();
    let second = origins
        .par_iter()
        .enumerate()
        .filter(|(k, hit)| {
            let s = scene.segment(hit.segment);
            let p = s.axis_point(hit.v).as_vec3();
            // A low-discrepancy direction per ray (golden-ratio sequences).
            let u0 = (*k as f64 * 0.618_033_988_7).fract();
            let u1 = (*k as f64 * 0.754_877_666_2).fract();
            let d = crate::light::uniform_sphere([u0, u1]).as_vec3();
            let key = s.key;
            scene
                .bvh
                .intersect(p, d, 0.0, f32::INFINITY, |k| k.abs_diff(key) <= 2)
                .is_some()
        })
        .count();
    let s1 = t1.elapsed().as_secs_f64();
    (
        RayFigures {
            rays: (w * h) as u64,
            hit_fraction: n_hit as f64 / (w * h) as f64,
            mrays_per_s: (w * h) as f64 / s0.max(1e-9) / 1e6,
        },
        RayFigures {
            rays: origins.len() as u64,
            hit_fraction: second as f64 / origins.len().max(1) as f64,
            mrays_per_s: origins.len() as f64 / s1.max(1e-9) / 1e6,
        },
    )
}

/// Renders `scene` with each of `strategies` at `spp`, one after the other in this run.
pub fn strategies(
    scene: &Scene,
    strategies: &[(Strategy, bool)],
    spp: u32,
    seed: u64,
) -> Result<Vec<StrategyFigures>> {
    let mut out = Vec::new();
    for &(strategy, mis) in strategies {
        let opts = RenderOptions {
            settings: Settings {
                strategy,
                mis,
                max_depth: 32,
            },
            spp: Some(spp),
            seconds: None,
            seed,
        };
        let (_, r) = render(scene, &opts, &AtomicBool::new(false), &|_, _| {})?;
        let paths = (scene.camera.width * scene.camera.height) as f64 * r.spp as f64;
        out.push(StrategyFigures {
            name: format!(
                "{}{}",
                match strategy {
                    Strategy::Uniform => "uniform",
                    Strategy::Bcsdf => "bcsdf",
                },
                if mis { "+mis" } else { "" }
            ),
            spp: r.spp,
            seconds: r.seconds,
            rays: r.rays,
            mrays_per_s: r.mrays_per_s,
            ns_per_path: r.seconds * 1e9 / paths.max(1.0),
            ns_per_bounce: r.ns_per_bounce,
        });
    }
    Ok(out)
}

/// The report of a render benchmark (`filum bench render`).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderBench {
    /// The scene.
    pub scene: String,
    /// Its segments.
    pub segments: usize,
    /// Seconds to build its BVH.
    pub bvh_build_seconds: f64,
    /// The BVH's bytes.
    pub bvh_bytes: usize,
    /// Threads.
    pub threads: usize,
    /// Closest-hit throughput of camera rays.
    pub camera_rays: RayFigures,
    /// Closest-hit throughput of bounce rays.
    pub bounce_rays: RayFigures,
    /// Renders per BCSDF and strategy.
    pub renders: Vec<BcsdfRenders>,
}

/// The renders with one BCSDF.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BcsdfRenders {
    /// Its file.
    pub bcsdf: String,
    /// What it is.
    pub kind: String,
    /// One render per strategy.
    pub strategies: Vec<StrategyFigures>,
}

/// Renders `scene` (a built-in name or a scene file) with each BCSDF file of `bcsdf` (none:
/// the scene's own materials) and every strategy it can sample with, `spp` samples per pixel
/// each, at `size` (none: the scene's); every file is opened before any work.
pub fn run(
    scene: &str,
    bcsdf: &[std::path::PathBuf],
    size: Option<(usize, usize)>,
    spp: u32,
) -> Result<RenderBench> {
    use crate::{BuildOptions, SceneFile};
    if spp == 0 {
        return Err(filum_core::Error::input(
            "spp = 0: ask for at least one sample per pixel",
        ));
    }
    let (file, src) = SceneFile::load(scene)?;
    let sets: Vec<Option<std::path::PathBuf>> = if bcsdf.is_empty() {
        vec![None]
    } else {
        bcsdf.iter().cloned().map(Some).collect()
    };
    let mut scenes = Vec::new();
    for b in &sets {
        scenes.push(Scene::build(
            &file,
            &src,
            &BuildOptions {
                bcsdf: b.clone(),
                size,
                ..Default::default()
            },
        )?);
    }
    let (camera_rays, bounce_rays) = rays(&scenes[0]);
    let mut renders = Vec::new();
    for (b, scene) in sets.iter().zip(&scenes) {
        let mut list = vec![(Strategy::Uniform, true)];
        if scene
            .materials
            .iter()
            .all(|m| m.bcsdf.bcsdf().flags().sampling)
        {
            list.push((Strategy::Bcsdf, false));
            list.push((Strategy::Bcsdf, true));
        }
        renders.push(BcsdfRenders {
            bcsdf: b
                .as_ref()
                .map_or_else(|| "scene materials".into(), |p| p.display().to_string()),
            kind: scene.materials[0].bcsdf.kind().to_string(),
            strategies: strategies(scene, &list, spp, 1)?,
        });
    }
    let s = &scenes[0].stats;
    Ok(RenderBench {
        scene: src.name,
        segments: s.segments,
        bvh_build_seconds: s.bvh_build_seconds,
        bvh_bytes: s.bvh_bytes,
        threads: rayon::current_num_threads(),
        camera_rays,
        bounce_rays,
        renders,
    })
}
