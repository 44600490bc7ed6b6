//! Supervision, the way systemd expects it: when the pipeline thread or the link task
//! ends on its own (a panic, or the link giving up), serving on without them would only
//! answer "the pipeline thread has stopped" forever. Instead each reports its end here;
//! the daemon then closes what it can, logs why and exits with a failure status, so that
//! `Restart=on-failure` starts it again.

use std::fmt;
use tokio::sync::mpsc;

/// A part of the daemon that ended by itself, and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Death {
    pub what: &'static str,
    pub why: String,
}

impl fmt::Display for Death {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "the {} {}", self.what, self.why)
    }
}

/// Where the parts report their end.
#[derive(Clone, Debug)]
pub struct Reporter(mpsc::UnboundedSender<Death>);

/// The daemon's end of the reports.
pub struct Deaths(mpsc::UnboundedReceiver<Death>);

pub fn channel() -> (Reporter, Deaths) {
    let (tx, rx) = mpsc::unbounded_channel();
    (Reporter(tx), Deaths(rx))
}

impl Reporter {
    pub fn report(&self, what: &'static str, why: impl Into<String>) {
        let _ = self.0.send(Death { what, why: why.into() });
    }
}

impl Deaths {
    /// The next report; pending for ever once every reporter is gone (nothing can die).
    pub async fn next(&mut self) -> Death {
        match self.0.recv().await {
            Some(d) => d,
            None => std::future::pending().await,
        }
    }
}

/// Spawns a thread whose end is reported as `what`: a panic with its message, a return as
/// "stopped". (At shutdown the daemon no longer listens, so an orderly end is no fault.)
pub fn thread(
    name: &str,
    what: &'static str,
    reporter: Reporter,
    f: impl FnOnce() + Send + 'static,
) -> std::io::Result<std::thread::JoinHandle<()>> {
    std::thread::Builder::new().name(name.into()).spawn(move || {
        let why = match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
            Ok(()) => "stopped".to_string(),
            Err(p) => {
                let msg = p
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| p.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "a non-text payload".into());
                format!("panicked: {msg}")
            }
        };
        reporter.report(what, why);
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_thread_that_panics_or_returns_is_reported_with_why() {
        let (r, mut deaths) = channel();
        let t = thread("t1", "pipeline thread", r.clone(), || panic!("index out of bounds")).unwrap();
        assert!(t.join().is_ok(), "the panic is caught and reported, not propagated");
        let d = deaths.next().await;
        assert_eq!(d.to_string(), "the pipeline thread panicked: index out of bounds");
        thread("t2", "pipeline thread", r.clone(), || ()).unwrap().join().unwrap();
        assert_eq!(deaths.next().await.why, "stopped");
        r.report("link", "ended: the port is gone");
        assert_eq!(deaths.next().await.to_string(), "the link ended: the port is gone");
    }
}
