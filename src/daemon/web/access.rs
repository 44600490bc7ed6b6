//! Who may use the console: the token that control commands need, and the checks of
//! `Host` and `Origin` that keep pages of other sites out (DNS rebinding).
//!
//! The token is written at start to `run_dir/web-token`, mode 0640 with the control
//! socket's group: whoever may use the control socket may read it, nobody else. Anything
//! the query socket answers needs no token: on loopback it is what any local user in the
//! query group could ask anyway.

use rand::RngCore;
use std::io::Write;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::Path;

/// Mode of `web-token`: the owner and the control socket's group.
pub const TOKEN_MODE: u32 = 0o640;

/// The secret a page shows to run control commands; new at every start.
#[derive(Clone)]
pub struct Token(String);

impl Token {
    /// 128 random bits from the operating system, as 32 hex digits.
    pub fn generate() -> Token {
        let mut b = [0u8; 16];
        rand::rngs::OsRng.fill_bytes(&mut b);
        Token(b.iter().map(|x| format!("{x:02x}")).collect())
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Compares in time independent of where the strings differ.
    pub fn matches(&self, given: &str) -> bool {
        let (a, b) = (self.0.as_bytes(), given.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
    }

    /// Writes the token, one line, to `path` (mode 0640, group `gid`), replacing an
    /// earlier run's.
    pub fn write(&self, path: &Path, gid: Option<u32>) -> std::io::Result<()> {
        let _ = std::fs::remove_file(path);
        let mut f = std::fs::OpenOptions::new().write(true).create_new(true).mode(0o600).open(path)?;
        if let Some(g) = gid {
            std::os::unix::fs::chown(path, None, Some(g))?;
        }
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(TOKEN_MODE))?;
        writeln!(f, "{}", self.0)?;
        f.sync_all()
    }
}

/// Whether a `Host` header names this console: `localhost`, an IP address (a page of
/// another site never carries one of these as its host), or one of `extra` (`[web]
/// hosts`); any port.
pub fn host_allowed(host: &str, extra: &[String]) -> bool {
    let name = host_name(host).to_ascii_lowercase();
    let name = name.trim_end_matches('.');
    name == "localhost"
        || name.trim_start_matches('[').trim_end_matches(']').parse::<std::net::IpAddr>().is_ok()
        || extra.iter().any(|h| h.eq_ignore_ascii_case(name))
}

/// The host name of a `Host` header, without its port (`[::1]:8790` → `[::1]`).
fn host_name(host: &str) -> &str {
    let host = host.trim();
    if host.starts_with('[') {
        return host.find(']').map_or(host, |i| &host[..=i]);
    }
    host.rsplit_once(':').map_or(host, |(n, _)| n)
}

/// Whether a WebSocket's `Origin` (absent for programs other than browsers) is the page's
/// own: `http://` and the request's `Host`, exactly.
pub fn origin_allowed(origin: Option<&str>, host: &str) -> bool {
    match origin {
        None => true,
        Some(o) => o.strip_prefix("http://").is_some_and(|rest| rest.eq_ignore_ascii_case(host.trim())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hosts_of_other_sites_are_refused() {
        let extra = vec!["rig1.example".to_string()];
        for ok in ["localhost:8790", "127.0.0.1:8790", "[::1]:9000", "10.0.0.5", "LOCALHOST", "rig1.example:8790"] {
            assert!(host_allowed(ok, &extra), "{ok}");
        }
        for bad in ["evil.example:8790", "localhost.evil.example", "127.0.0.1.evil.example:80", "", "rig1"] {
            assert!(!host_allowed(bad, &extra), "{bad}");
        }
    }

    #[test]
    fn only_the_page_s_own_origin_may_open_a_websocket() {
        assert!(origin_allowed(None, "127.0.0.1:8790"));
        assert!(origin_allowed(Some("http://127.0.0.1:8790"), "127.0.0.1:8790"));
        assert!(!origin_allowed(Some("http://evil.example:8790"), "127.0.0.1:8790"));
        assert!(!origin_allowed(Some("http://localhost:8790"), "127.0.0.1:8790"));
        assert!(!origin_allowed(Some("https://127.0.0.1:8790"), "127.0.0.1:8790"));
        assert!(!origin_allowed(Some("null"), "127.0.0.1:8790"));
    }

    #[test]
    fn the_token_is_random_compared_whole_and_written_0640() {
        let (a, b) = (Token::generate(), Token::generate());
        assert_eq!(a.as_str().len(), 32);
        assert_ne!(a.as_str(), b.as_str());
        assert!(a.matches(a.as_str()));
        assert!(!a.matches(b.as_str()));
        assert!(!a.matches(&a.as_str()[..31]));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("web-token");
        a.write(&p, None).unwrap();
        b.write(&p, None).unwrap();
        assert_eq!(std::fs::metadata(&p).unwrap().permissions().mode() & 0o7777, TOKEN_MODE);
        assert_eq!(std::fs::read_to_string(&p).unwrap(), format!("{}\n", b.as_str()));
    }
}
