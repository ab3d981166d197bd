//! `filum scenes`: the built-in scenes, one as TOML, or a check of a scene file.

use filum_core::Result;
use filum_render::scene::{SceneFile, BUILTIN};

/// Arguments of `filum scenes`.
pub type Args = super::Show;

/// A built-in scene in the list.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Entry {
    /// Its name.
    pub name: String,
    /// What it shows.
    pub description: String,
}

/// The `--json` report of `filum scenes`.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct List {
    /// The built-in scenes.
    pub scenes: Vec<Entry>,
}

/// The `--json` report of `filum scenes NAME`.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    /// Where it came from.
    pub name: String,
    /// About how many segments it builds.
    pub segments_estimate: usize,
    /// The scene.
    pub scene: SceneFile,
}

/// Runs `filum scenes`.
pub fn run(a: Args) -> Result<()> {
    match &a.name {
        None => {
            if a.print.json {
                let scenes = BUILTIN
                    .iter()
                    .map(|(n, d, _)| Entry {
                        name: n.to_string(),
                        description: d.to_string(),
                    })
                    .collect();
                super::print_report(&List { scenes });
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
            } else if a.print.json {
                super::print_report(&Summary {
                    name: src.name.clone(),
                    segments_estimate: scene.segment_estimate(),
                    scene: scene.clone(),
                });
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
