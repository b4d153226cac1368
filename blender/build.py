"""Builds the SketchFace extension zip: stages this folder with the sketchface
wheel in ./wheels (listed in the manifest's `wheels`), validates it with
Blender's own extension tool (inside the bpy wheel, or a Blender binary),
and builds the zip.

    python blender/build.py --wheel target/wheels/sketchface-*.whl --out dist

Prints the zip's path.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def blender_ext() -> list[str]:
    """The command of Blender's extension tool: `blender_ext.py` of the bpy
    wheel under this Python, else `blender --command extension`."""
    try:
        import importlib.util

        spec = importlib.util.find_spec("bpy")
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.origin:
        for cli in Path(spec.origin).parent.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"):
            return [sys.executable, str(cli)]
    blender = shutil.which("blender")
    if blender:
        return [blender, "--factory-startup", "--command", "extension"]
    raise SystemExit("neither the bpy module (pip install bpy) nor a `blender` binary is here: install one to build the extension")


def stage(wheels: list[Path], into: Path) -> Path:
    src = into / "sketchface"
    shutil.copytree(HERE, src, ignore=shutil.ignore_patterns("__pycache__", "tests", "build.py", "bench.py", "render_docs.py", "dist", "wheels"))
    (src / "wheels").mkdir()
    for w in wheels:
        shutil.copy2(w, src / "wheels" / w.name)
    manifest = src / "blender_manifest.toml"
    listed = ", ".join(f'"./wheels/{w.name}"' for w in wheels)
    text, count = re.subn(r"(?m)^wheels = \[.*\]$", f"wheels = [{listed}]", manifest.read_text())
    if count != 1:
        raise SystemExit(f"{manifest}: no `wheels = [...]` line to fill")
    manifest.write_text(text)
    return src


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--wheel", type=Path, action="append", required=True, help="a sketchface wheel (repeat for several platforms)")
    ap.add_argument("--out", type=Path, default=HERE / "dist", help="folder for the zip")
    args = ap.parse_args()
    for w in args.wheel:
        if not w.is_file():
            raise SystemExit(f"{w}: no such wheel; build it with `maturin build --release` in crates/sketchface_py")
    tool = blender_ext()
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        src = stage(args.wheel, Path(tmp))
        subprocess.run([*tool, "validate", "--valid-tags=", str(src)], check=True)
        subprocess.run([*tool, "build", "--valid-tags=", "--source-dir", str(src), "--output-dir", str(args.out.resolve())], check=True)
    zips = sorted(args.out.glob("sketchface-*.zip"), key=lambda p: p.stat().st_mtime)
    if not zips:
        raise SystemExit(f"the build wrote no zip into {args.out}")
    print(zips[-1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
