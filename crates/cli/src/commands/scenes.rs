//! `filum scenes`: the built-in scenes, one as TOML, or a check of a scene file.

use filum_core::Result;
use filum_render::scene::{SceneFile, SceneList, BUILTIN};

/// Arguments of `filum scenes`.
pub type Args = super::Show;

/// Runs `filum scenes`.
pub fn run(a: Args) -> Result<()> {
    match &a.name {
        None => {
            if a.print.json {
                super::print_report(&SceneList::builtin());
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
                super::print_report(&scene.summary(&src.name));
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
