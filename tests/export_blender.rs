//! A real client opens what `buyofu export` writes: Blender (`blender -b`, its own BVH
//! importer `bpy.ops.import_anim.bvh`) reads an exported take, and the world position of
//! every joint it computes, on every frame, is the exported site's within 1 mm.
//!
//! Without `blender` on the PATH the test prints `skipping: blender not installed` and
//! passes, except under `CI=true`, where the check must run.

use buyofu::mocap::bvh;
use buyofu::synthetic::{Actor, Performance};
use std::path::Path;
use std::process::{Command, Output};

fn buyofu(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_buyofu")).args(args).output().expect("buyofu runs");
    assert!(
        out.status.success(),
        "buyofu {args:?}\nstdout: {}\nstderr: {}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn blender_present() -> bool {
    Command::new("blender").arg("--version").output().is_ok_and(|o| o.status.success())
}

/// Imports the BVH with Blender's own importer, axes unconverted (forward Y, up Z is
/// Blender's own, so the file's coordinates stay as written) and unscaled, then prints
/// every pose bone's head in world space, frame by frame, as JSON. Debian's Blender 3.4 runs
/// on Python 3.11, where its BVH importer's `open(path, 'rU')` is an error (the `U` mode was
/// removed in 3.11): `open` drops the `U` for it.
const SCRIPT: &str = r#"
import bpy, sys, json, builtins
_open = builtins.open
def _open_without_u(file, mode="r", *args, **kwargs):
    return _open(file, mode.replace("U", ""), *args, **kwargs)
builtins.open = _open_without_u
argv = sys.argv[sys.argv.index("--") + 1:]
path, out, frames = argv[0], argv[1], int(argv[2])
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_anim.bvh(filepath=path, axis_forward='Y', axis_up='Z', global_scale=1.0,
    rotate_mode='NATIVE', use_fps_scale=False, frame_start=1)
ob = [o for o in bpy.context.scene.objects if o.type == 'ARMATURE'][0]
scene = bpy.context.scene
poses = []
for f in range(1, frames + 1):
    scene.frame_set(f)
    poses.append({pb.name: list(ob.matrix_world @ pb.head) for pb in ob.pose.bones})
with open(out, "w") as fh:
    json.dump(poses, fh)
"#;

#[test]
fn blender_puts_every_joint_on_its_exported_site() {
    if !blender_present() {
        if std::env::var("CI").as_deref() == Ok("true") {
            panic!("CI=true but blender is not installed (.ci/run installs it)");
        }
        println!("skipping: blender not installed");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut clip = Performance::kata(&Actor::preset(3), 7, 1.0).clip(30.0);
    let n = 240.min(clip.frames());
    clip.root.truncate(n);
    clip.local.truncate(n * clip.skeleton.len());
    let kata = dir.path().join("kata.bvh");
    bvh::write_file(&clip, &kata).unwrap();
    let db = dir.path().join("db");
    let d = db.to_str().unwrap();
    buyofu(&["import", "--db", d, kata.to_str().unwrap()]);
    for frame in ["raw", "standardized"] {
        let bvh_out = dir.path().join(format!("{frame}.bvh"));
        let csv_out = dir.path().join(format!("{frame}.csv"));
        let common = ["export", "--db", d, "--take", "1", "--from", "20", "--to", "220", "--frame", frame];
        buyofu(&[&common[..], &["--out", bvh_out.to_str().unwrap()]].concat());
        buyofu(&[&common[..], &["--format", "csv", "--out", csv_out.to_str().unwrap()]].concat());
        let json = dir.path().join(format!("{frame}.json"));
        let out = Command::new("blender")
            .args(["-b", "--factory-startup", "--python-exit-code", "1", "--python-expr", SCRIPT, "--"])
            .args([bvh_out.to_str().unwrap(), json.to_str().unwrap(), "200"])
            .output()
            .expect("blender runs");
        assert!(
            out.status.success() && json.exists(),
            "blender failed\nstdout: {}\nstderr: {}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        let got: Vec<serde_json::Map<String, serde_json::Value>> =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let want = sites_in_file_axes(&csv_out, frame == "standardized");
        assert_eq!(got.len(), 200);
        assert_eq!(want.len(), 200);
        let mut worst = 0.0f64;
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(g.len(), 15, "frame {k}: {g:?}");
            for (site, p) in w {
                let b: Vec<f64> = g[site].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
                let e = ((b[0] - p[0]).powi(2) + (b[1] - p[1]).powi(2) + (b[2] - p[2]).powi(2)).sqrt();
                worst = worst.max(e);
                assert!(e < 0.1, "{frame} frame {k} {site}: blender {b:?} cm, exported {p:?} cm ({e} cm)");
            }
        }
        println!("{frame}: 200 frames × 15 joints, largest difference {:.4} mm", worst * 10.0);
    }
}

/// The CSV's site positions (metres) in the BVH's axes and centimetres: the tracker frame's
/// +X → +z, +Y → −x, +Z → −y; the standardized frame's (+Z up, +Y left) +X → +z, +Y → +x,
/// +Z → +y.
fn sites_in_file_axes(csv: &Path, standardized: bool) -> Vec<Vec<(String, [f64; 3])>> {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (2..head.len())
                .step_by(7)
                .map(|c| {
                    let v = |i: usize| f[c + i].parse::<f64>().unwrap();
                    let site = head[c].trim_end_matches("_x").to_string();
                    let p = if standardized {
                        [v(1) * 100.0, v(2) * 100.0, v(0) * 100.0]
                    } else {
                        [-v(1) * 100.0, -v(2) * 100.0, v(0) * 100.0]
                    };
                    (site, p)
                })
                .collect()
        })
        .collect()
}
