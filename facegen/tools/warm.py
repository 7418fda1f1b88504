"""Numba's compiled warp kernels, made ready ahead of the first real warp.

``python -m facegen.tools.warm`` (``make setup`` runs it after the install) and the
workbench's warm-up thread (``workbench/state.py``) call :func:`warm_kernels`: a generate in
each warp mode on a small synthetic face, which compiles the kernels into numba's disk cache
the first time (15-20 s) and loads them from it afterwards (under a second).
"""

from __future__ import annotations

import facegen
from facegen.tools.synthetic import render_face


def warm_kernels() -> None:
    """Generate "happy" in both warp modes on :func:`render_face` ``(0)``."""
    face = render_face(0)
    for mode in ("smooth", "triangles"):
        facegen.generate(face.image, face.points, "happy",
                         params=facegen.Params().replace(warp={"mode": mode}))


if __name__ == "__main__":
    warm_kernels()
