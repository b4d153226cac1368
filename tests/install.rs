//! `cargo install` gives a tool that works on its own: from a clone of this
//! checkout, installed into a temporary root, the clone then deleted, the
//! binary runs jobs importing `rigs/builtin` and `rigs/ict` from a folder
//! of their own, and says which commit it is.

mod support;

use std::process::Command;

#[test]
fn an_installed_binary_runs_jobs_after_the_checkout_is_gone() {
    let root = support::root();
    let tmp = tempfile::tempdir().unwrap();
    let clone = tmp.path().join("clone");
    let git = Command::new("git").args(["clone", "-q", "--no-hardlinks"]).arg(&root).arg(&clone).status();
    let Ok(status) = git else {
        panic!("git is needed to clone the checkout for this test");
    };
    assert!(status.success(), "git clone failed");
    let head = Command::new("git").args(["rev-parse", "--short=12", "HEAD"]).current_dir(&clone).output().unwrap();
    let head = String::from_utf8_lossy(&head.stdout).trim().to_owned();
    let inst = tmp.path().join("inst");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    // The checkout's build cache (or the one CARGO_TARGET_DIR names): the
    // release build `cargo run --release` made is reused.
    let target = std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root.join("target"), std::path::PathBuf::from);
    let out = Command::new(cargo)
        .env("CARGO_TARGET_DIR", &target)
        .args(["install", "--quiet", "--offline", "--locked", "--path"])
        .arg(clone.join("crates/sketchface_cli"))
        .arg("--root")
        .arg(&inst)
        .output()
        .unwrap();
    assert!(out.status.success(), "cargo install failed: {}", String::from_utf8_lossy(&out.stderr));
    std::fs::remove_dir_all(&clone).unwrap();
    let bin = inst.join("bin/sketchface");

    let version = Command::new(&bin).arg("--version").output().unwrap();
    let version = String::from_utf8_lossy(&version.stdout).into_owned();
    assert!(version.contains(&format!("commit {head}")), "{version} does not name commit {head}");

    // A job of the user's own, away from any checkout.
    let job_dir = tmp.path().join("studio/job");
    std::fs::create_dir_all(&job_dir).unwrap();
    for f in ["job.rhai", "strokes.svg"] {
        std::fs::copy(root.join("examples/builtin-surprise").join(f), job_dir.join(f)).unwrap();
    }
    let run = |job: &std::path::Path, out: &std::path::Path| {
        Command::new(&bin)
            .arg("run")
            .arg(job)
            .arg("--out")
            .arg(out)
            .current_dir(tmp.path())
            .env_remove("SKETCHFACE_SCRIPTS")
            .output()
            .unwrap()
    };
    let o = run(&job_dir.join("job.rhai"), &tmp.path().join("out-builtin"));
    assert!(o.status.success(), "rigs/builtin: {}", String::from_utf8_lossy(&o.stderr));
    assert!(tmp.path().join("out-builtin/result.obj").is_file());

    // A rig script of the user's own in the job's folder wins over the
    // built-in one of the same name.
    std::fs::create_dir_all(job_dir.join("rigs")).unwrap();
    std::fs::write(job_dir.join("rigs/builtin.rhai"), "fn rig() { throw \"the studio's own rigs/builtin\" }\n").unwrap();
    let o = run(&job_dir.join("job.rhai"), &tmp.path().join("out-own"));
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("the studio's own rigs/builtin"));

    // rigs/ict, with ICT-FaceKit where SKETCHFACE_ICT_DIR says.
    if let Some(ict) = support::ict_dir() {
        let ict_job = tmp.path().join("studio/ict");
        std::fs::create_dir_all(&ict_job).unwrap();
        for f in ["job.rhai", "strokes.svg"] {
            std::fs::copy(root.join("examples/ict-smile").join(f), ict_job.join(f)).unwrap();
        }
        let o = Command::new(&bin)
            .arg("run")
            .arg(ict_job.join("job.rhai"))
            .arg("--out")
            .arg(tmp.path().join("out-ict"))
            .env("SKETCHFACE_ICT_DIR", &ict)
            .env_remove("SKETCHFACE_SCRIPTS")
            .output()
            .unwrap();
        assert!(o.status.success(), "rigs/ict: {}", String::from_utf8_lossy(&o.stderr));
        assert!(tmp.path().join("out-ict/weights.json").is_file());
    }
}
