//! `buyofu web-url`: the browser console's URL with its token (as Jupyter prints), read
//! from the files the daemon writes into its run directory.

use crate::client::SocketArgs;
use buyofu::daemon::web::{TOKEN_FILE, URL_FILE};
use std::process::ExitCode;

pub fn run(s: &SocketArgs) -> anyhow::Result<ExitCode> {
    let dir = s.dir()?;
    let url_path = dir.join(URL_FILE);
    let url = match std::fs::read_to_string(&url_path) {
        Ok(u) => u.trim().to_string(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => anyhow::bail!(
            "{} does not exist: buyofud serves no console there (set [web] listen, or start it with --web ADDR)",
            url_path.display()
        ),
        Err(e) => anyhow::bail!("{}: {e}", url_path.display()),
    };
    let token_path = dir.join(TOKEN_FILE);
    match std::fs::read_to_string(&token_path) {
        Ok(t) => println!("{url}#token={}", t.trim()),
        Err(e) => {
            println!("{url}");
            eprintln!(
                "buyofu: {}: {e}: without the token the page runs query commands only (the token is readable by \
                 the control socket's group)",
                token_path.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
