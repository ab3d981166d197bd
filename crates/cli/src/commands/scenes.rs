//! `filum scenes`: the built-in scenes, one as TOML, or a check of a scene file.

use filum_core::Result;
use filum_render::scene::{SceneFile, BUILTIN};

/// Arguments of `filum scenes`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A built-in scene name or a scene file: show (and check) that one.
    pub name: Option<String>,
    /// Print the scene as TOML, a starting point for your own.
    #[arg(long)]
    pub toml: bool,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `filum scenes`.
pub fn run(a: Args) -> Result<()> {
    match &a.name {
        None => {
            if a.json {
                let list: Vec<_> = BUILTIN
                    .iter()
                    .map(|(n, d, _)| serde_json::json!({"name": n, "description": d}))
                    .collect();
                super::print_json(&serde_json::json!({ "scenes": list }));
            } else {
                for (n, d, _) in BUILTIN {
                    println!("{n:>14}  {d}");
                }
            }
        }
        Some(name) => {
            let (scene, src) = SceneFile::load(name)?;
            if a.toml {
                match BUILTIN.iter().find(|(n, _, _)| n == name) {
                    Some((_, _, text)) => print!("{text}"),
                    None => print!(
                        "{}",
                        toml::to_string_pretty(&scene)
                            .map_err(|e| filum_core::Error::input(e.to_string()))?
                    ),
                }
            } else if a.json {
                super::print_json(&serde_json::json!({
                    "name": src.name,
                    "segments_estimate": scene.segment_estimate(),
                    "scene": scene,
                }));
            } else {
                println!(
                    "{}: valid; about {} segments",
                    src.name,
                    scene.segment_estimate()
                );
            }
        }
    }
    Ok(())
}
