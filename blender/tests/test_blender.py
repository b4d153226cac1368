"""The Blender extension, in Blender (the bpy module of PyPI, headless): its
manifest validates and builds into a zip with the wheel inside; installed
from that zip, Sketch turns Grease Pencil strokes into a shape key that is
what `sketchface run` makes of the same strokes."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent


def _need_bpy():
    try:
        import importlib.util

        found = importlib.util.find_spec("bpy") is not None
    except ValueError:
        found = False
    if not found:
        if os.environ.get("CI") == "true":
            pytest.fail("bpy is not installed: CI installs it (pip install bpy); the extension's tests cannot skip there")
        pytest.skip("bpy is not installed (pip install bpy)")


@pytest.fixture(scope="session")
def extension_zip(wheel, tmp_path_factory) -> Path:
    _need_bpy()
    out = tmp_path_factory.mktemp("dist")
    done = subprocess.run([sys.executable, str(ROOT / "blender" / "build.py"), "--wheel", str(wheel), "--out", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    z = Path(done.stdout.strip().splitlines()[-1])
    assert z.is_file(), done.stdout
    return z


def run_case(extension_zip, tmp_path, case, strokes, rig_script, **extra) -> dict:
    out = tmp_path / f"{case}.json"
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "blender-user"))
    cmd = [sys.executable, str(HERE / "blender_case.py"), "--zip", str(extension_zip), "--case", case, "--strokes", str(strokes), "--rig-script", rig_script, "--out", str(out)]
    for k, v in extra.items():
        cmd += [f"--{k}", str(v)]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-4000:]
    r = json.loads(out.read_text())
    r["sketch"] = np.load(out.with_suffix(".sketch.npy"))
    r["f1"] = np.load(out.with_suffix(".f1.npy"))
    print(case, "in Blender: Sketch ms (cold, warm, warm):", [round(t) for t in r["sketch_ms"]], "build face ms:", round(r["build_face_ms"]))
    return r


def read_obj_vertices(path: Path) -> np.ndarray:
    rows = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
    return np.array(rows, dtype=np.float64)


def cli_result(run, job, out):
    run("run", str(job), "--out", str(out))
    return json.loads((out / "weights.json").read_text())["weights"], read_obj_vertices(out / "result.obj")


def check_against_cli(r, run, example, tmp_path, rig):
    # `sketchface run` on the job the extension ran (its strokes as read
    # from the Grease Pencil layers): the same key, the same F1 weights.
    weights, final = cli_result(run, r["export"], tmp_path / "cli")
    assert sorted(r["weights"]) == sorted(weights)
    for name, w in weights.items():
        assert r["weights"][name] == pytest.approx(w, abs=1e-5), name
    assert r["sketch"].shape == final.shape
    np.testing.assert_allclose(r["sketch"], final, atol=1e-5)
    np.testing.assert_allclose(r["f1"], rig.evaluate(weights), atol=1e-5)
    # And the example's own job on its own files: the camera and strokes came
    # through Blender (single precision) unchanged but for rounding.
    weights0, final0 = cli_result(run, example, tmp_path / "example")
    for name, w in weights0.items():
        assert r["weights"][name] == pytest.approx(w, abs=5e-3), name
    np.testing.assert_allclose(r["sketch"], final0, atol=2e-3 * rig.length_scale)
    assert r["projection_px"] < 1e-2, r["projection_px"]
    # The Grease Pencil data are untouched; the keys are added once, then replaced.
    assert r["gp_untouched"]
    assert r["keys"][-2:] == ["sketch_f1", "sketch"] and r["keys_after_rerun"] == r["keys"]
    assert r["addon"] == "bl_ext.user_default.sketchface"
    assert "extensions" in r["sketchface_file"], r["sketchface_file"]
    assert any("`notes` is not a region" in n for n in r["notes"]), r["notes"]
    assert "camera" in r["no_camera"] and "camera" in r["no_camera_status"]


# A known pose of the built-in rig, inside what its shapes reach.
POSE = {"jawOpen": 0.35, "mouthSmile_L": 0.4, "mouthSmile_R": 0.25, "eyeWide_L": 0.5, "eyeBlink_R": 0.3, "browUp_L": 0.6, "browDown_R": 0.4}
REGIONS = ["mouth", "eye_l", "eye_r", "brow_l", "brow_r"]


def test_the_built_in_rig_sketched_in_blender_is_what_sketchface_run_gives(extension_zip, sketchface, run, tmp_path):
    # Strokes along the known pose's chains, seen through the rig's camera,
    # as a stroke file and a job script of the built-in rig.
    rig = sketchface.Rig.load("builtin")
    posed = rig.evaluate(POSE)
    camera = sketchface.builtin_camera()
    strokes = [
        {"region": n, "closed": rig.landmarks[n]["closed"], "points": sketchface.project(camera, posed[rig.landmarks[n]["vertices"]]).tolist()}
        for n in REGIONS
    ]
    pose_dir = tmp_path / "pose"
    pose_dir.mkdir()
    (pose_dir / "strokes.json").write_text(json.dumps({"strokes": strokes}))
    regions = ", ".join(f'#{{ name: "{n}", landmarks: rig::{n}() }}' for n in REGIONS)
    (pose_dir / "job.rhai").write_text(
        'import "rigs/builtin" as rig;\n'
        f'#{{ rig: rig::rig(), camera: rig::camera(), lifting_surface: rig::skin(), roi: rig::roi(), strokes: "strokes.json", regions: [{regions}] }}\n'
    )
    r = run_case(extension_zip, tmp_path, "builtin", pose_dir / "strokes.json", "rigs/builtin")
    check_against_cli(r, run, pose_dir / "job.rhai", tmp_path, rig)
    # The pose comes back in Blender (measured through Python: 0.0108 cm
    # mean over the ROI, against the neutral's 0.191).
    roi = rig.groups["face"]
    error = np.linalg.norm(r["sketch"][roi] - posed[roi], axis=1).mean()
    assert error < 0.016, error
    # Chains rig init found on the Blender mesh: the key is what `sketchface
    # run` makes of the exported job (the face saved as its rig).
    assert r["found_chains"] == ["brow_l", "brow_r", "eye_l", "eye_r", "mouth", "skin"]
    weights, final = cli_result(run, r["export_init"], tmp_path / "cli-init")
    np.testing.assert_allclose(np.load(tmp_path / "builtin.init.npy"), final, atol=1e-5)
    # Picked in Edit Mode: saved in the order picked, walked along the mesh's
    # edges through every pick, and sketched with.
    picked = r["picked"]
    assert picked["saved"] == {"picks": picked["picks"], "closed": True}
    walk = r["picked_walk"]
    assert [v for v in walk if v in picked["picks"]] == picked["picks"] and len(walk) > 3 * len(picked["picks"])
    assert r["overlay"] == ["FINISHED"]


def test_ict_facekit_imported_into_blender_five_regions(extension_zip, sketchface, run, ict_dir, tmp_path):
    job = ROOT / "examples" / "truth-06" / "job.rhai"
    r = run_case(extension_zip, tmp_path, "ict", job.parent / "strokes.svg", "rigs/ict", ict=ict_dir)
    check_against_cli(r, run, job, tmp_path, sketchface.Rig.load(ict_dir, neutral="generic_neutral_mesh.obj"))
