"""sketchface for Python: turn an artist's 2D strokes into facial expressions
on a blendshape rig.

    import sketchface
    rig = sketchface.Rig.load("builtin")
    session = sketchface.Session(rig)          # keeps the prepared solvers
    result = session.run({
        "camera": sketchface.builtin_camera(),
        "regions": [{"name": "mouth", "landmarks": {"set": "mouth"}, "strokes": pixels}],
    })
    result.weights, result.positions, result.report

A job is a dict with the keys of a Rhai job script (scripts/README.md), or
the path of a job script. Errors are ``sketchface.SketchfaceError``, with the
same message and ``fix:`` line as the command line.
"""

from ._native import (  # noqa: F401
    Result,
    Rig,
    Session,
    SketchfaceError,
    __version__,
    builtin_camera,
    plugins,
    project,
    read_strokes,
    rig_init,
    rig_script,
    walk_chain,
)

__all__ = [
    "Result",
    "Rig",
    "Session",
    "SketchfaceError",
    "builtin_camera",
    "plugins",
    "project",
    "read_strokes",
    "rig_init",
    "rig_script",
    "walk_chain",
]
