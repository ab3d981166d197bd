//! `filum completions`: the shell's tab completion of every command, option and value list,
//! generated from the same grammar the binary parses with (so it cannot drift from it).

use clap_complete::Shell;
use filum_core::Result;

/// Arguments of `filum completions`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Install, for example:\n  \
    bash:  filum completions bash > ~/.local/share/bash-completion/completions/filum\n  \
    zsh:   filum completions zsh > ~/.zfunc/_filum   (with fpath+=~/.zfunc before compinit)\n  \
    fish:  filum completions fish > ~/.config/fish/completions/filum.fish")]
pub struct Args {
    /// The shell to write the completion script for.
    #[arg(value_enum)]
    pub shell: Shell,
}

/// Runs `filum completions SHELL`: the script on stdout.
pub fn run(a: Args) -> Result<()> {
    let mut script = Vec::new();
    clap_complete::generate(a.shell, &mut crate::Cli::grammar(), "filum", &mut script);
    print!("{}", String::from_utf8_lossy(&script));
    Ok(())
}
