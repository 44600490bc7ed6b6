//! A writer killed with SIGKILL mid-take loses nothing it had flushed.
//!
//! The test re-runs its own binary as a child (selected by `CHILD_ENV`), which opens a
//! store, begins a take and appends deterministic frames, flushing every ~50 ms and
//! printing the last flushed seq after each flush. The parent reads those lines, kills the
//! child while it is appending, reopens the store and checks the take frame by frame.

use buyofu::frame::{Frame, Pose, Sample};
use buyofu::key::Key;
use buyofu::part::Part;
use buyofu::store::{BoundarySource, MotionId, NewMotion, Store, StoreError, TakeId, TakeSource, TakeState};
use glam::{Quat, Vec3};
use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const CHILD_ENV: &str = "BUYOFU_STORE_CRASH_CHILD";
const SENSORS: usize = 15;

/// The frame of `seq`: every field depends on `seq` alone.
fn frame(seq: u64) -> Frame {
    let mut f = Frame::new(SENSORS);
    f.received_ns = 5_000_000_000 + seq * 33_333_333;
    f.device_counter = (seq % 3 != 0).then_some((seq as u32).wrapping_mul(2_654_435_761));
    for (i, s) in f.samples_mut().iter_mut().enumerate() {
        let t = seq as f32 * 0.02 + i as f32 * 0.7;
        *s = Sample {
            pose: Pose {
                pos: Vec3::new(t.sin(), t.cos(), -1.0 - 0.01 * i as f32),
                rot: Quat::from_rotation_y(t) * Quat::from_rotation_z(0.1 * i as f32),
            },
            valid: (seq + i as u64) % 13 != 0,
            saturated: (seq + 2 * i as u64) % 17 == 0,
        };
    }
    f
}

/// Frames compared bit for bit (f32 `==` would equate 0.0 and −0.0).
fn bits(f: &Frame) -> Vec<u32> {
    let mut v = vec![
        f.received_ns as u32,
        (f.received_ns >> 32) as u32,
        f.device_counter.map_or(0, |c| c),
        f.device_counter.is_some() as u32,
        f.len() as u32,
    ];
    for s in f.samples() {
        v.push(s.valid as u32 | (s.saturated as u32) << 1);
        v.extend(s.pose.pos.to_array().map(f32::to_bits));
        v.extend(s.pose.rot.to_array().map(f32::to_bits));
    }
    v
}

fn motion(take: TakeId) -> NewMotion {
    let key: Key = "DDDEEBCCCCBCCDDDEEEDCBCDDCCDEE".parse().unwrap();
    NewMotion {
        take,
        part: Part::RightArm,
        start: 0,
        end: 30,
        source: BoundarySource::Detected,
        values: vec![0.5; key.len()],
        key,
        name: None,
    }
}

/// Child mode: runs only when the parent sets `CHILD_ENV` (a no-op test otherwise).
#[test]
fn store_crash_child() {
    let Ok(dir) = std::env::var(CHILD_ENV) else {
        return;
    };
    let store = Store::open(dir.as_ref()).expect("child: open");
    let take = store
        .begin_take(
            "crash",
            None,
            TakeSource::Live { port: "/dev/null".into() },
            None,
            &buyofu::site::SiteMap::default(),
            None,
        )
        .expect("child: begin take");
    let mut out = std::io::stdout().lock();
    writeln!(out, "TAKE {take}").unwrap();
    let mut w = store.frame_writer(take).expect("child: writer");
    let mut seq = 0u64;
    let mut flushes = 0u32;
    let mut last_flush = Instant::now();
    loop {
        for _ in 0..10 {
            w.append(seq, &frame(seq)).expect("child: append");
            seq += 1;
        }
        if last_flush.elapsed() >= Duration::from_millis(50) {
            w.flush().expect("child: flush");
            last_flush = Instant::now();
            flushes += 1;
            if flushes % 3 == 1 {
                let m = store.add_motion(motion(take)).expect("child: motion");
                store.flush().expect("child: flush motion");
                writeln!(out, "MOTION {m}").unwrap();
            }
            writeln!(out, "FLUSHED {}", seq - 1).unwrap();
            out.flush().unwrap();
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn store_sigkill_mid_take_keeps_every_flushed_frame() {
    if std::env::var(CHILD_ENV).is_ok() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["store_crash_child", "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let pid = child.id() as libc::pid_t;
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let (mut take, mut last_flushed, mut flushes) = (None, None, 0);
    let mut motions = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    while flushes < 12 {
        assert!(Instant::now() < deadline, "the child stopped reporting flushes");
        let line = lines.next().expect("child ended early").unwrap();
        match report(&line) {
            Some(("TAKE", t)) => take = Some(TakeId(t)),
            Some(("MOTION", m)) => motions.push(MotionId(m)),
            Some(("FLUSHED", s)) => {
                last_flushed = Some(s);
                flushes += 1;
                if flushes == 1 {
                    // Another process holds the database: refused, clearly.
                    let e = Store::open(dir.path()).err().expect("open while the child runs");
                    assert!(matches!(e, StoreError::InUse { .. }), "{e}");
                    assert!(e.to_string().contains("held by another process"), "{e}");
                }
            }
            _ => {} // the test harness's own lines
        }
    }
    // Mid-append: between flushes, 20 ms after the last one.
    std::thread::sleep(Duration::from_millis(20));
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    // Flush reports that were already on their way count too.
    for line in lines.map_while(Result::ok) {
        match report(&line) {
            Some(("FLUSHED", s)) => last_flushed = Some(s),
            Some(("MOTION", m)) => motions.push(MotionId(m)),
            _ => {}
        }
    }
    let status = child.wait().unwrap();
    assert!(!status.success(), "the child must have been killed");
    let (take, last_flushed) = (take.unwrap(), last_flushed.unwrap());

    let store = Store::open(dir.path()).unwrap();
    assert_eq!(store.recovered(), &[take]);
    let rec = store.take(take).unwrap().unwrap();
    assert_eq!(rec.state, TakeState::Interrupted);
    let mut n = 0u64;
    for item in store.frames(take) {
        let (seq, f) = item.unwrap();
        assert_eq!(seq, n, "seqs contiguous from 0");
        assert_eq!(bits(&f), bits(&frame(seq)), "frame {seq} as written");
        n += 1;
    }
    assert!(n > last_flushed, "{n} frames stored, but seq {last_flushed} was reported flushed");
    assert_eq!(rec.frames, n);
    assert_eq!(store.frame_count(take).unwrap(), n);
    eprintln!("killed after {flushes} flushes: last flushed seq {last_flushed}, {n} frames recovered");

    // Nothing handed out before the crash is handed out again.
    let next = store
        .begin_take(
            "after",
            None,
            TakeSource::Live { port: "/dev/null".into() },
            None,
            &buyofu::site::SiteMap::default(),
            None,
        )
        .unwrap();
    assert!(next > take);
    let m = store.add_motion(motion(next)).unwrap();
    assert!(!motions.is_empty(), "the child reported motions");
    assert!(motions.iter().all(|&old| m > old));
    // Every motion reported flushed is there, indexed under its take.
    let of_take: Vec<MotionId> = store.motions_of_take(take).unwrap().into_iter().map(|r| r.id).collect();
    for id in &motions {
        assert!(of_take.contains(id), "motion {id} was flushed");
    }
}

/// A child's report in a line of its stdout: `TAKE n`, `MOTION n`, `FLUSHED seq`, possibly
/// after the test harness's "test store_crash_child ... " on the same line.
fn report(line: &str) -> Option<(&'static str, u64)> {
    ["TAKE", "MOTION", "FLUSHED"].into_iter().find_map(|word| {
        let at = line.find(&format!("{word} "))?;
        let n = line[at + word.len() + 1..].split_whitespace().next()?;
        Some((word, n.parse().ok()?))
    })
}
