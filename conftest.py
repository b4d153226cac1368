"""Shared fixtures of the Python tests: the sketchface wheel, built once from
this checkout with maturin into the shared build folder and unpacked on
sys.path; the command line built from the same checkout; the ICT rig."""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", Path.home() / ".cache" / "sketchface-target"))
CI = os.environ.get("CI") == "true"


def _build_wheel() -> Path:
    out = TARGET / "wheels"
    for old in out.glob("sketchface-*.whl"):
        old.unlink()
    env = dict(os.environ, CARGO_TARGET_DIR=str(TARGET))
    subprocess.run(
        [sys.executable, "-m", "maturin", "build", "--release", "--quiet", "-o", str(out)],
        cwd=ROOT / "crates" / "sketchface_py",
        env=env,
        check=True,
    )
    wheels = sorted(out.glob("sketchface-*.whl"))
    assert len(wheels) == 1, f"maturin wrote {wheels}"
    return wheels[0]


@pytest.fixture(scope="session")
def wheel(tmp_path_factory) -> Path:
    """The abi3 wheel of this checkout."""
    return _build_wheel()


@pytest.fixture(scope="session")
def sketchface(wheel, tmp_path_factory):
    """`import sketchface` from the wheel (unpacked, not installed)."""
    site = tmp_path_factory.mktemp("site")
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site)
    sys.path.insert(0, str(site))
    import sketchface as module

    assert Path(module.__file__).is_relative_to(site), module.__file__
    return module


@pytest.fixture(scope="session")
def cli() -> Path:
    """The `sketchface` command line of this checkout (the dev build the Rust tests use)."""
    env = dict(os.environ, CARGO_TARGET_DIR=str(TARGET))
    subprocess.run(["cargo", "build", "--quiet", "-p", "sketchface_cli"], cwd=ROOT, env=env, check=True)
    exe = TARGET / "debug" / "sketchface"
    assert exe.is_file(), exe
    return exe


@pytest.fixture(scope="session")
def ict_dir() -> Path:
    """ICT-FaceKit (../shared/data/ict-facekit): skipped where it is missing, but in CI."""
    d = Path(os.environ.get("SKETCHFACE_ICT_DIR", ROOT.parent / "shared" / "data" / "ict-facekit"))
    if not (d / "generic_neutral_mesh.obj").is_file():
        if CI:
            pytest.fail(f"ICT-FaceKit is not at {d}: CI needs ../shared beside the clone")
        pytest.skip(f"ICT-FaceKit is not at {d}")
    return d


def run_cli(cli: Path, *args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([str(cli), *args], cwd=cwd, capture_output=True, text=True, check=True)


@pytest.fixture
def run(cli):
    return lambda *args, **kw: run_cli(cli, *args, **kw)


def pytest_report_header(config):
    return [f"sketchface build folder: {TARGET}", f"maturin: {shutil.which('maturin') or 'python -m maturin'}"]
