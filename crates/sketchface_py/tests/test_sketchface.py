"""sketchface for Python: the same answers as `sketchface run`, rigs from
arrays, errors as exceptions, the GIL released while solving."""

import json
import threading
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[3]
SURPRISE = ROOT / "examples" / "builtin-surprise" / "job.rhai"
REGIONS = ["mouth", "eye_l", "eye_r", "brow_l", "brow_r"]
# A known pose of the built-in rig, inside what its shapes reach.
POSE = {"jawOpen": 0.35, "mouthSmile_L": 0.4, "mouthSmile_R": 0.25, "eyeWide_L": 0.5, "eyeBlink_R": 0.3, "browUp_L": 0.6, "browDown_R": 0.4}


def read_obj_vertices(path: Path) -> np.ndarray:
    rows = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
    return np.array(rows, dtype=np.float64)


def pose_strokes(sketchface, rig, weights, camera):
    """Each region's chain of the posed rig, seen through the camera: strokes
    drawn exactly along the expression."""
    posed = rig.evaluate(weights)
    strokes = {}
    for name in REGIONS:
        chain = rig.landmarks[name]
        pixels = sketchface.project(camera, posed[chain["vertices"]])
        strokes[name] = {"points": pixels, "closed": chain["closed"]}
    return strokes


def builtin_job(sketchface, strokes, **extra):
    return {
        "camera": sketchface.builtin_camera(),
        "lifting_surface": {"group": "skin"},
        "roi": {"group": "face"},
        "regions": [{"name": n, "landmarks": {"set": n}, "strokes": strokes[n]} for n in REGIONS],
        **extra,
    }


def test_a_job_script_gives_what_sketchface_run_gives(sketchface, run, tmp_path):
    session = sketchface.Session(sketchface.Rig.load("builtin"))
    result = session.run(SURPRISE)
    run("run", str(SURPRISE), "--out", str(tmp_path))
    cli = json.loads((tmp_path / "weights.json").read_text())["weights"]
    assert sorted(result.weights) == sorted(cli)
    for name, w in cli.items():
        assert result.weights[name] == pytest.approx(w, abs=1e-12), name
    # result.obj holds f32 text.
    obj = read_obj_vertices(tmp_path / "result.obj")
    assert obj.shape == result.positions.shape
    np.testing.assert_allclose(result.positions, obj, atol=1e-5)
    assert result.report["regions"][0]["name"] == "mouth"


def test_a_known_pose_is_recovered_with_the_weights_sketchface_run_gives(sketchface, run, tmp_path):
    rig = sketchface.Rig.load("builtin")
    camera = sketchface.builtin_camera()
    strokes = pose_strokes(sketchface, rig, POSE, camera)
    result = sketchface.Session(rig).run(builtin_job(sketchface, strokes, truth=POSE))
    # The face comes back: mean distance to the pose over the ROI, measured
    # 0.0108 cm against the neutral's 0.191 (the shapes' weights trade off:
    # a smile and mouthWide make much the same mouth).
    roi = rig.groups["face"]
    error = np.linalg.norm(result.positions[roi] - rig.evaluate(POSE)[roi], axis=1).mean()
    assert error < 0.016, error
    assert result.report["face_error"]["result"] == pytest.approx(error, rel=1e-9)
    assert result.report["face_error"]["neutral"] > 10 * error
    # The landmarks lie on their stroke points (F2's hard constraints).
    for region in result.report["regions"]:
        assert region["result"]["landmark_sq_px"] < 1e-12, region
        assert region["f1"]["landmark_sq_px"] > 1.0, region
    # The same job as a script and a stroke file, through the command line.
    (tmp_path / "strokes.json").write_text(
        json.dumps({"strokes": [{"region": n, "closed": s["closed"], "points": s["points"].tolist()} for n, s in strokes.items()]})
    )
    regions = ", ".join(f'#{{ name: "{n}", landmarks: rig::{n}() }}' for n in REGIONS)
    (tmp_path / "job.rhai").write_text(
        'import "rigs/builtin" as rig;\n'
        f"#{{ rig: rig::rig(), camera: rig::camera(), lifting_surface: rig::skin(), roi: rig::roi(), strokes: \"strokes.json\", regions: [{regions}] }}\n"
    )
    run("run", str(tmp_path / "job.rhai"), "--out", str(tmp_path / "out"))
    cli = json.loads((tmp_path / "out" / "weights.json").read_text())["weights"]
    for name, w in cli.items():
        assert result.weights[name] == pytest.approx(w, abs=1e-12), name
    np.testing.assert_allclose(result.positions, read_obj_vertices(tmp_path / "out" / "result.obj"), atol=1e-5)


def test_a_rig_from_arrays_solves_as_the_rig_it_was_read_from(sketchface):
    rig = sketchface.Rig.load("builtin")
    copy = sketchface.Rig.from_arrays(
        rig.neutral,
        {n: rig.shape_deltas(n) for n in rig.shape_names},
        rig.polygons,
        unit="cm",
        name="copy",
    )
    assert (copy.vertex_count, copy.face_count, copy.shape_names) == (rig.vertex_count, rig.face_count, rig.shape_names)
    assert copy.length_scale == pytest.approx(rig.length_scale, rel=1e-12)
    # As positions, and with faces as triangles: the same shapes.
    posed = {n: rig.neutral + rig.shape_deltas(n) for n in rig.shape_names}
    again = sketchface.Rig.from_arrays(rig.neutral.astype(np.float32), posed, rig.polygons, shapes_are="positions")
    np.testing.assert_allclose(again.shape_deltas("jawOpen"), rig.shape_deltas("jawOpen"), atol=1e-5)

    strokes = pose_strokes(sketchface, rig, POSE, sketchface.builtin_camera())
    groups = rig.groups
    explicit = {
        "camera": sketchface.builtin_camera(),
        "lifting_surface": {"vertices": groups["skin"]},
        "roi": {"vertices": groups["face"]},
        "regions": [{"name": n, "landmarks": rig.landmarks[n], "strokes": strokes[n]} for n in REGIONS],
    }
    a = sketchface.Session(rig).run(explicit)
    b = sketchface.Session(copy).run(explicit)
    np.testing.assert_allclose(b.weights_array, a.weights_array, atol=1e-12)
    np.testing.assert_allclose(b.positions, a.positions, atol=1e-9)


def test_a_warm_session_reuses_its_solvers_and_gives_the_same_answer(sketchface):
    rig = sketchface.Rig.load("builtin")
    session = sketchface.Session(rig)
    strokes = pose_strokes(sketchface, rig, POSE, sketchface.builtin_camera())
    cold = session.run(builtin_job(sketchface, strokes))
    warm = session.run(builtin_job(sketchface, strokes))
    assert not cold.report["f2_cached"] and warm.report["f2_cached"]
    np.testing.assert_allclose(warm.positions, cold.positions, atol=1e-9)
    # A stroke given beside a job script replaces the script's file.
    script = session.run(SURPRISE, strokes={"mouth": strokes["mouth"]})
    alone = session.run(SURPRISE)
    mouth = script.report["regions"][0]
    assert mouth["result"]["landmark_sq_px"] < 1e-12
    # The mouth drawn here (measured: F1 misses it by 600 px², the script's
    # exaggerated one by 4,454), the other regions the script's strokes.
    assert mouth["f1"]["landmark_sq_px"] < alone.report["regions"][0]["f1"]["landmark_sq_px"] / 4
    assert script.report["regions"][1]["stroke_samples"] == alone.report["regions"][1]["stroke_samples"]


def test_results_are_written_as_sketchface_run_writes_them(sketchface, tmp_path):
    result = sketchface.Session(sketchface.Rig.load("builtin")).run(SURPRISE)
    result.write(tmp_path / "out")
    assert sorted(p.name for p in (tmp_path / "out").iterdir() if not p.name.startswith(".")) == [
        "report.json",
        "report.png",
        "result.glb",
        "result.obj",
        "weights.json",
    ]
    assert json.loads((tmp_path / "out" / "weights.json").read_text())["weights"] == result.weights


def test_errors_are_python_exceptions_with_the_message_and_fix(sketchface):
    rig = sketchface.Rig.load("builtin")
    session = sketchface.Session(rig)
    strokes = pose_strokes(sketchface, rig, POSE, sketchface.builtin_camera())
    with pytest.raises(sketchface.SketchfaceError, match="did you mean `alpha`") as e:
        session.run(builtin_job(sketchface, strokes, alpah=0.1))
    assert "alpha" in e.value.fix
    with pytest.raises(sketchface.SketchfaceError, match="landmark set `mouthx`") as e:
        job = builtin_job(sketchface, strokes)
        job["regions"][0]["landmarks"] = {"set": "mouthx"}
        session.run(job)
    assert "brow_l, brow_r, eye_l, eye_r, mouth" in e.value.fix
    with pytest.raises(sketchface.SketchfaceError, match="no stroke") as e:
        job = builtin_job(sketchface, strokes)
        del job["regions"][1]["strokes"]
        session.run(job)
    with pytest.raises(sketchface.SketchfaceError, match="leave `rig` out"):
        session.run({**builtin_job(sketchface, strokes), "rig": "builtin"})
    with pytest.raises(sketchface.SketchfaceError, match=r"\(2, 3\)|\(m, 2\)|pixels"):
        job = builtin_job(sketchface, strokes)
        job["regions"][0]["strokes"] = np.zeros((2, 3))
        session.run(job)
    with pytest.raises(sketchface.SketchfaceError, match="nowhere.rhai") as e:
        session.run(ROOT / "nowhere.rhai")
    assert e.value.fix
    with pytest.raises(sketchface.SketchfaceError, match="shape `jawOpen`: has 3 rows"):
        sketchface.Rig.from_arrays(rig.neutral, {"jawOpen": np.zeros((3, 3))}, rig.triangles)
    with pytest.raises(sketchface.SketchfaceError, match="row 1 is not finite"):
        bad = rig.neutral.copy()
        bad[1, 2] = np.nan
        sketchface.Rig.from_arrays(bad, {}, rig.triangles)
    with pytest.raises(sketchface.SketchfaceError, match="face"):
        sketchface.Rig.from_arrays(rig.neutral, {}, np.array([[0, 1, rig.vertex_count]]))


def test_the_gil_is_released_while_solving(sketchface):
    rig = sketchface.Rig.load("builtin")
    strokes = pose_strokes(sketchface, rig, POSE, sketchface.builtin_camera())
    job = builtin_job(sketchface, strokes, strategy="correspond.exhaustive")
    inside = threading.Event()
    done = threading.Event()

    def solve():
        inside.set()
        sketchface.Session(rig).run(job)
        done.set()

    worker = threading.Thread(target=solve)
    worker.start()
    inside.wait()
    # Python code runs beside the solve: with the GIL held, this loop would
    # wait for the whole run before its first few turns.
    turns = 0
    while not done.is_set():
        turns += 1
    worker.join()
    assert turns > 1000, turns


def test_strokes_read_as_sketchface_reads_them(sketchface):
    strokes = sketchface.read_strokes(SURPRISE.parent / "strokes.svg")
    assert sorted(s["region"] for s in strokes) == sorted(REGIONS)
    assert all(s["points"].shape[1] == 2 and len(s["points"]) > 2 for s in strokes)


def test_rig_scripts_and_rig_init_give_chains(sketchface):
    rig = sketchface.Rig.load("builtin")
    script = sketchface.rig_script("rigs/builtin", ["mouth", "eye_l"])
    assert set(script["regions"]) >= set(REGIONS)
    assert script["chains"]["mouth"] == rig.landmarks["mouth"]
    assert script["vertex_count"] == rig.vertex_count
    assert script["roi"] == rig.groups["face"]
    with pytest.raises(sketchface.SketchfaceError, match="no region `nose`"):
        sketchface.rig_script("rigs/builtin", ["nose"])
    init = sketchface.rig_init(rig)
    assert set(init["chains"]) == set(REGIONS)
    # Closed loops round the mouth and eyes, open brows; every vertex on the skin rig init found.
    skin = set(init["skin"])
    for name, chain in init["chains"].items():
        assert chain["closed"] == (name in ("mouth", "eye_l", "eye_r")), name
        assert len(chain["vertices"]) >= 4 and set(chain["vertices"]) <= skin, name


def test_the_readme_example_runs(sketchface, tmp_path, monkeypatch):
    import re

    text = (ROOT / "README.md").read_text()
    code = re.search(r"## Python.*?```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(code, scope)
    # The pose the stroke was drawn from comes back (jawOpen 0.4).
    assert abs(scope["result"].weights["jawOpen"] - 0.4) < 0.05
    assert (tmp_path / "out" / "weights.json").is_file()


def test_ci_runs_the_readmes_test_command():
    import re

    first = re.search(r"```sh\n(.*?)```", (ROOT / "README.md").read_text(), re.S).group(1).splitlines()
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if line.strip() and not line.startswith("#")]
    assert first[0] == "cargo run --release -- demo"
    assert ci[-1] == first[1], "the README's test command and .ci/run's last line differ"
