//! The browser console (issue 13) against buyofud on the simulator: the WebSocket speaks the
//! sockets' protocol, control commands need the token, other origins and hosts are refused
//! (a plain WebSocket client); and the page in a real headless Chromium (Debian's
//! `chromium` and `chromium-driver` over WebDriver) shows the live figure, starts a take,
//! names a motion, searches and plays a hit back. Screenshots of each view go to
//! `target/tmp/web-console/`.

mod daemon_util;
mod webdriver;

use daemon_util::{assert_shape, doc_examples, example, Rig, RigOptions};
use serde_json::{json, Value};
use std::io::{Read, Write};
use std::os::unix::fs::PermissionsExt;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

/// One test at a time: the capture rate measured in one must not share the two cores with
/// the other's browser.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn web_rig(extra: &str) -> Rig {
    let extra = format!("[web]\nlisten = \"127.0.0.1:0\"\n\n{extra}");
    Rig::start(RigOptions { extra, ..RigOptions::default() })
}

/// `http://127.0.0.1:PORT/` and the token, from the files the daemon wrote.
fn url_and_token(rig: &Rig) -> (String, String) {
    let url = std::fs::read_to_string(rig.run_dir.join("web-url")).expect("web-url").trim().to_string();
    let token = std::fs::read_to_string(rig.run_dir.join("web-token")).expect("web-token").trim().to_string();
    (url, token)
}

fn host_of(url: &str) -> String {
    url.trim_start_matches("http://").trim_end_matches('/').to_string()
}

type Ws = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>;

fn ws_connect(url: &str, query: &str, origin: Option<&str>) -> Result<Ws, tungstenite::Error> {
    let mut req = format!("ws://{}/ws{query}", host_of(url)).into_client_request().unwrap();
    if let Some(o) = origin {
        req.headers_mut().insert("Origin", o.parse().unwrap());
    }
    let (mut ws, _) = tungstenite::connect(req)?;
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    }
    Ok(ws)
}

fn recv(ws: &mut Ws) -> Value {
    loop {
        match ws.read().expect("a message") {
            Message::Text(t) => return serde_json::from_str(t.as_str()).expect("JSON"),
            Message::Close(c) => panic!("closed: {c:?}"),
            _ => {}
        }
    }
}

/// Sends a request and returns its reply (pushes in between are skipped).
fn ask(ws: &mut Ws, req: Value) -> Value {
    let id = req["id"].clone();
    ws.send(Message::Text(req.to_string().into())).unwrap();
    loop {
        let v = recv(ws);
        if v.get("id") == Some(&id) {
            return v;
        }
    }
}

/// The status line of a raw HTTP request with the given headers.
fn http_status(url: &str, path: &str, headers: &str) -> String {
    let mut s = std::net::TcpStream::connect(host_of(url)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(s, "GET {path} HTTP/1.1\r\n{headers}Connection: close\r\n\r\n").unwrap();
    let mut out = String::new();
    let _ = s.read_to_string(&mut out);
    out
}

#[test]
fn the_websocket_speaks_the_sockets_protocol_and_refuses_what_it_must() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let rig = web_rig("[watch]\nstuck_ms = 600\n");
    let (url, token) = url_and_token(&rig);
    let host = host_of(&url);
    let mode = std::fs::metadata(rig.run_dir.join("web-token")).unwrap().permissions().mode() & 0o7777;
    assert_eq!(mode, 0o640, "web-token's mode");

    // The page, with its policy; another site's Host (DNS rebinding) is refused.
    let page = http_status(&url, "/", &format!("Host: {host}\r\n"));
    assert!(page.starts_with("HTTP/1.1 200"), "{page}");
    let lower = page.to_ascii_lowercase();
    assert!(lower.contains("content-security-policy: default-src 'none'; script-src 'self'"), "{page}");
    assert!(
        !lower.contains("http://") || !lower.contains("<script src=\"http"),
        "the page loads nothing from elsewhere"
    );
    let rebound = http_status(&url, "/", "Host: evil.example:8790\r\n");
    assert!(rebound.starts_with("HTTP/1.1 403"), "{rebound}");

    // Another Origin cannot open the WebSocket; the page's own can.
    match ws_connect(&url, "", Some("http://evil.example:8790")) {
        Err(tungstenite::Error::Http(r)) => assert_eq!(r.status(), 403),
        Err(e) => panic!("expected HTTP 403, got {e}"),
        Ok(_) => panic!("a WebSocket from another origin was accepted"),
    }
    let docs = doc_examples();
    let mut q = ws_connect(&url, "", Some(&format!("http://{host}"))).expect("the page's own origin");
    let hello = recv(&mut q);
    assert_shape(example(&docs, "web-greeting", "VERSION"), &hello, "web VERSION");
    assert_eq!(hello["socket"], "web");
    assert_eq!(hello["control"], false);

    // Without the token: query commands as on the query socket, control commands refused.
    let refused = ask(&mut q, example(&docs, "web-request", "unauthorized").clone());
    assert_shape(example(&docs, "web-reply", "unauthorized"), &refused, "unauthorized");
    assert_eq!(refused["code"], "unauthorized", "{refused}");
    let r = ask(&mut q, json!({"cmd": "status", "id": "s"}));
    assert_eq!(r["code"], "unauthorized", "{r}");
    let d = ask(&mut q, json!({"cmd": "devices", "id": 2}));
    assert_eq!(d["class"], "DEVICES", "{d}");
    let u = ask(&mut q, json!({"cmd": "take.begin", "id": 3}));
    assert_eq!(u["code"], "unknown_command", "{u}");
    assert!(u["message"].as_str().unwrap().contains("on the query socket"), "{u}");
    q.send(Message::Text("[1,2,3]".into())).unwrap();
    assert_eq!(recv(&mut q)["code"], "not_object");
    let mut qc = rig.query();
    let takes = qc.ok(json!({"cmd": "takes"}));
    assert_eq!(takes["takes"].as_array().unwrap().len(), 0, "nothing was started: {takes}");

    // A wrong token is said so, and grants nothing.
    let mut wrong = ws_connect(&url, "?token=00000000000000000000000000000000", None).unwrap();
    assert_eq!(recv(&mut wrong)["control"], false);
    assert_eq!(recv(&mut wrong)["code"], "unauthorized");

    // With the token: control commands too, on the same connection as a watch.
    let mut c = ws_connect(&url, &format!("?token={token}"), Some(&format!("http://{host}"))).unwrap();
    assert_eq!(recv(&mut c)["control"], true);
    let w = ask(&mut c, example(&docs, "web-request", "watch").clone());
    assert_shape(example(&docs, "web-reply", "watch"), &w, "watch");
    let s = ask(&mut c, example(&docs, "web-request", "status").clone());
    assert_shape(example(&docs, "web-reply", "status"), &s, "status");
    assert_eq!(s["watchers"], 1, "{s}");
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let v = recv(&mut c);
        if v["class"] == "FRAME" {
            assert_shape(example(&docs, "push", "FRAME"), &v, "FRAME over the WebSocket");
            break;
        }
        assert!(Instant::now() < deadline, "no FRAME pushed");
    }

    // Capture first: a browser that watches and never reads slows nothing, and is let go.
    let mut stuck = stuck_watcher(&url);
    let t0 = Instant::now();
    let started = ask(&mut c, json!({"cmd": "take.start", "actor": "W", "id": 7}));
    assert_eq!(started["class"], "ACK", "{started}");
    std::thread::sleep(Duration::from_secs(3));
    let stopped = ask(&mut c, json!({"cmd": "take.stop", "id": 8}));
    assert_eq!(stopped["class"], "ACK", "{stopped}");
    let elapsed = t0.elapsed().as_secs_f64();
    let frames = stopped["frames"].as_u64().unwrap() as f64;
    assert!(frames >= 0.93 * 30.0 * elapsed, "{frames} frames in {elapsed:.2} s with a stuck browser");
    let dev = qc.ok(json!({"cmd": "devices"}));
    assert_eq!(dev["devices"][0]["overflow"], 0, "{dev}");
    let takes = qc.ok(json!({"cmd": "takes"}));
    assert_eq!(takes["takes"][0]["actor"], "W", "{takes}");
    let deadline = Instant::now() + Duration::from_secs(10);
    let closed = loop {
        match stuck.read() {
            Ok(Message::Close(c)) => break c.map(|c| c.reason.to_string()).unwrap_or_default(),
            Ok(_) => assert!(Instant::now() < deadline, "the stuck WebSocket is still open"),
            Err(e) => break e.to_string(),
        }
    };
    assert!(!closed.is_empty());
}

/// A WebSocket that watches every frame with a tiny receive buffer, and is then never read.
fn stuck_watcher(url: &str) -> Ws {
    let s = std::net::TcpStream::connect(host_of(url)).unwrap();
    daemon_util::small_receive_buffer(&s);
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let req = format!("ws://{}/ws", host_of(url)).into_client_request().unwrap();
    let (ws, _) = tungstenite::client(req, tungstenite::stream::MaybeTlsStream::Plain(s)).expect("handshake");
    let mut ws = ws;
    ws.send(Message::Text(json!({"cmd": "watch", "frames": "raw", "id": 1}).to_string().into())).unwrap();
    ws
}

fn screenshot_dir() -> std::path::PathBuf {
    let d = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("web-console");
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn cli(rig: &Rig, args: &[&str]) -> Value {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_buyofu"))
        .args(args)
        .arg("--json")
        .arg("--socket-dir")
        .arg(&rig.run_dir)
        .output()
        .expect("buyofu runs");
    assert!(out.status.success(), "buyofu {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("buyofu {args:?}: {e}"))
}

fn number(s: &str) -> u64 {
    s.trim().parse().unwrap_or(0)
}

#[test]
fn the_console_in_a_real_browser() {
    let Some((driver, browser)) = webdriver::tools() else {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("chromium and chromium-driver are missing (.ci/run installs them)");
        }
        eprintln!("SKIPPED: the browser test needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)");
        return;
    };
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let t0 = Instant::now();
    // The browser first: calibrating from the page needs the performer's still start.
    let b = webdriver::Browser::start(driver, browser, 1400, 1000);
    let extra = "[web]\nlisten = \"127.0.0.1:0\"\n";
    let rig = Rig::start(RigOptions { extra: extra.into(), still_s: 6.0, ..RigOptions::default() });
    let (url, token) = url_and_token(&rig);
    let out = screenshot_dir();
    let secs = Duration::from_secs;
    // The URL `buyofu web-url` prints.
    let printed = std::process::Command::new(env!("CARGO_BIN_EXE_buyofu"))
        .args(["web-url", "--socket-dir"])
        .arg(&rig.run_dir)
        .output()
        .unwrap();
    let printed = String::from_utf8(printed.stdout).unwrap().trim().to_string();
    assert_eq!(printed, format!("{url}#token={token}"));
    b.goto(&printed);
    b.wait_text("#conn", "connected · control", secs(10));
    // The console log is read: a message logged now is seen, and nothing else was logged.
    b.js("console.error('buyofu-probe')", json!([]));
    let log = b.console();
    assert!(log.iter().any(|(_, m)| m.contains("buyofu-probe")), "the browser's log is not read: {log:?}");
    assert_eq!(log.len(), 1, "console messages while loading: {log:?}");

    // Calibrate from the page while the performer stands still.
    b.key("2");
    b.click("#btn-calibrate");
    b.wait_text("#takes-msg", "calibrated A1", secs(15));

    // Takes: a take started in the page is one `buyofu takes` lists.
    b.key("2");
    b.click("#btn-start");
    b.wait_text("#takes-msg", "take 1 started", secs(10));
    let takes = cli(&rig, &["takes"]);
    assert_eq!(takes["takes"][0]["id"], 1, "{takes}");
    assert_eq!(takes["takes"][0]["state"], "open", "{takes}");
    assert_eq!(takes["takes"][0]["actor"], "A1", "{takes}");
    std::thread::sleep(Duration::from_millis(1200));
    b.key("m");
    b.wait_text("#takes-msg", "boundary at frame", secs(10));
    std::thread::sleep(Duration::from_millis(1200));
    b.key("m");
    let latest = b.wait("the latest motion", secs(10), |b| {
        let t = b.text("#latest-motion");
        let id: u64 = t.strip_prefix('#')?.split(' ').next()?.parse().ok()?;
        (id > 5).then_some((id, t))
    });
    b.fill("#latest-name", "Age Uke");
    b.click("#btn-name-latest");
    // The latest may have moved on since (a mark stores five): the page says which it named.
    let said = b.wait_text("#takes-msg", "named", secs(10));
    let named: u64 = said.split(' ').nth(1).and_then(|n| n.parse().ok()).unwrap_or_else(|| panic!("{said}"));
    assert!(named >= latest.0, "{said}");
    let stored = rig.query().ok(json!({"cmd": "motion", "motion": named}));
    let part = stored["motion"]["part"].as_str().unwrap().to_string();
    assert_eq!(stored["motion"]["name"], "Age Uke", "the name given in the page is stored: {stored}");
    b.click("#btn-stop");
    b.wait_text("#takes-msg", "stopped", secs(10));
    b.wait_text("#takes-body", "closed", secs(5));
    std::fs::write(out.join("takes.png"), b.shot()).unwrap();

    // Rig: the frame number rises and the figure moves.
    b.key("1");
    let first = b.wait("frames", secs(10), |b| Some(number(&b.text("#rig-frame"))).filter(|n| *n > 0));
    let shot1 = b.shot_of("#rig-canvas");
    std::thread::sleep(secs(1));
    let later = number(&b.text("#rig-frame"));
    let shot2 = b.shot_of("#rig-canvas");
    assert!(later > first, "the frame number shown does not rise: {first} then {later}");
    assert_ne!(shot1, shot2, "two screenshots of the figure a second apart are the same");
    // Standardized frames (the calibration of A1 applies between takes).
    b.js(
        "const k = document.getElementById('rig-kind'); k.value = 'standardized'; k.dispatchEvent(new Event('change'))",
        json!([]),
    );
    b.wait("standardized frames", secs(10), |b| {
        (b.js("return document.getElementById('rig-canvas').dataset.kind", json!([])) == "standardized"
            && b.text("#rig-valid") == "15 of 15")
            .then_some(())
    });
    std::fs::write(out.join("rig-standardized.png"), b.shot()).unwrap();
    b.js(
        "const k = document.getElementById('rig-kind'); k.value = 'raw'; k.dispatchEvent(new Event('change'))",
        json!([]),
    );

    // The device's notices as they happen.
    rig.sim.as_ref().unwrap().unplug(Duration::from_millis(400));
    b.wait_text("#notices", "device lost", secs(10));
    b.wait_text("#notices", "device reconnected", secs(10));
    std::fs::write(out.join("rig.png"), b.shot()).unwrap();

    // Take: the timeline; clicking a motion plays its frames.
    b.key("3");
    b.wait("the timeline", secs(10), |b| {
        (b.js("return document.querySelectorAll('#timeline .motion[data-motion]').length", json!([])).as_u64()? >= 10)
            .then_some(())
    });
    b.click(&format!("#timeline .motion[data-motion=\"{named}\"]"));
    b.wait_text("#take-player .player-title", &format!("motion #{named}"), secs(10));
    b.click("#btn-play-take");
    let all = b.wait_text("#take-player .player-title", "all", secs(10));
    let stored = rig.query().ok(json!({"cmd": "takes"}))["takes"][0]["frames"].as_u64().unwrap();
    assert!(all.contains(&format!("all {stored} frames")), "{all}: the take has {stored}");
    std::fs::write(out.join("take.png"), b.shot()).unwrap();

    // Search: the page shows the hits `buyofu search` gives, and plays one.
    b.key("4");
    b.fill("#search-name", "Age Uke");
    b.js("document.getElementById('search-part').value = arguments[0]", json!([part]));
    b.fill("#search-mode", "ranked:3");
    b.click("#btn-search");
    b.wait_text("#search-msg", "hits for", secs(10));
    let shown = b.js(
        "return [...document.querySelectorAll('#hits-body tr')].map(r => [Number(r.dataset.motion), \
         Number(r.dataset.from), Number(r.dataset.to)])",
        json!([]),
    );
    let want = cli(&rig, &["search", "Age Uke", "--part", &part, "--mode", "ranked:3"]);
    let want: Vec<Value> =
        want["hits"].as_array().unwrap().iter().map(|h| json!([h["motion"], h["frames"][0], h["frames"][1]])).collect();
    assert!(!want.is_empty());
    assert_eq!(shown, Value::Array(want.clone()), "the page's hits are buyofu search's");
    b.click("#hits-body tr button");
    let (from, to) = (want[0][1].as_u64().unwrap(), want[0][2].as_u64().unwrap());
    let seqs: Vec<u64> = {
        let mut seen = Vec::new();
        let deadline = Instant::now() + secs(3);
        while Instant::now() < deadline && seen.len() < 4 {
            let v = b.js("return document.getElementById('search-player').dataset", json!([]));
            if v["first"].as_str() == Some(&from.to_string()) {
                let s = number(v["seq"].as_str().unwrap_or(""));
                if !seen.contains(&s) {
                    seen.push(s);
                }
                assert_eq!(number(v["last"].as_str().unwrap()), to - 1, "the hit's exact frames: {v}");
            }
            std::thread::sleep(Duration::from_millis(60));
        }
        seen
    };
    assert!(seqs.len() >= 2, "playback of the hit shows no frames moving: {seqs:?}");
    assert!(seqs.iter().all(|s| (from..to).contains(s)), "{seqs:?} outside {from}..{to}");
    std::fs::write(out.join("search.png"), b.shot()).unwrap();

    // Dictionary.
    b.key("5");
    b.wait_text("#dict-info", "entries", secs(10));
    b.wait_text("#dict-body", "age + uke", secs(5));
    std::fs::write(out.join("dictionary.png"), b.shot()).unwrap();

    // A page without the token may look but not steer.
    b.js("sessionStorage.clear()", json!([]));
    b.goto(&url);
    b.wait_text("#conn", "query only", secs(10));
    b.key("2");
    b.click("#btn-start");
    b.wait_text("#takes-msg", "unauthorized", secs(10));
    // The token entered once in the page grants control.
    b.fill("#token-input", &token);
    b.click("#token-form button");
    b.wait_text("#conn", "connected · control", secs(10));
    b.click("#btn-stop");
    b.wait_text("#takes-msg", "no_open_take", secs(10));

    let errors: Vec<_> = b.console().into_iter().filter(|(level, _)| level == "SEVERE" || level == "WARNING").collect();
    assert!(errors.is_empty(), "console errors: {errors:?}");
    eprintln!("browser test: {:.1} s; screenshots in {}", t0.elapsed().as_secs_f64(), out.display());
}

#[test]
fn the_console_binds_loopback_unless_an_address_is_named() {
    use buyofu::daemon::config::WebConfig;
    let addr = |l: &str| WebConfig { listen: l.into(), hosts: vec![] }.addr().map(|a| a.map(|a| a.to_string()));
    assert_eq!(addr("").unwrap(), None, "off by default");
    assert_eq!(addr("8790").unwrap().as_deref(), Some("127.0.0.1:8790"));
    assert_eq!(addr("localhost:8790").unwrap().as_deref(), Some("127.0.0.1:8790"));
    assert_eq!(addr("0.0.0.0:8790").unwrap().as_deref(), Some("0.0.0.0:8790"));
    assert_eq!(addr("[::1]:8790").unwrap().as_deref(), Some("[::1]:8790"));
    assert!(addr("rig1:8790").is_err() && addr("127.0.0.1").is_err());
    assert_eq!(buyofu::daemon::config::Config::default().web.listen, "", "off in the shipped configuration");
    let out = std::process::Command::new(daemon_util::daemon_bin())
        .args(["--check-config", "--web", "somewhere"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("web.listen = \"somewhere\""), "{err}");
}
