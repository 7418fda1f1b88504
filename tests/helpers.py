"""Plain builders the tests share (a hand-made face and picture, a fake batch pipeline, the
workbench under AppTest, the browser check). Not a test module: test files import it (``from
helpers import face_points``) where a fixture will not do (at collection time, in parametrize
lists, in the scripts spawned batch workers run); fixtures are in tests/conftest.py."""

from __future__ import annotations

import csv
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import facegen
from facegen.errors import FaceNotFoundError, InvalidParamsError
from facegen.points import FeaturePoints

REPO = Path(__file__).resolve().parent.parent


# --- a hand-made face (tests of the mesh, the expressions and generate) ---------------------

def face68(scale: float = 1.0, tilt_deg: float = 0.0) -> np.ndarray:
    """A hand-made neutral face on a 400 x 400 image (x, y), iBUG 68 order, scaled and tilted
    about (200, 200)."""
    brow = [(110, 130), (125, 120), (142, 117), (160, 118), (176, 123)]
    jaw = [(95 + i * 13.1, 200 + 100 * np.sin(np.pi * i / 16)) for i in range(17)]
    nose = [(200, 140), (200, 155), (200, 170), (200, 185), (182, 200), (191, 203),
            (200, 205), (209, 203), (218, 200)]
    eye = [(120, 150), (130, 144), (144, 144), (156, 151), (144, 155), (130, 155)]
    mouth_out = [(165, 240), (178, 233), (191, 229), (200, 231), (209, 229), (222, 233),
                 (235, 240), (222, 249), (210, 253), (200, 254), (190, 253), (178, 249)]
    mouth_in = [(172, 240), (190, 237), (200, 238), (210, 237), (228, 240), (210, 243),
                (200, 244), (190, 243)]
    pts = np.array(jaw + brow + [(400 - x, y) for x, y in brow[::-1]] + nose + eye
                   + [(400 - x, y) for x, y in [eye[3], eye[2], eye[1], eye[0], eye[5],
                                                 eye[4]]]
                   + mouth_out + mouth_in, dtype=float)
    assert pts.shape == (68, 2)
    c = np.array([200.0, 200.0])
    a = np.deg2rad(tilt_deg)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return (pts - c) @ rot.T * scale + c


def face_points(**kw) -> FeaturePoints:
    """:func:`face68` as FeaturePoints with the Table 1 correction points."""
    return FeaturePoints.from_ibug68(face68(**kw)).with_corrections()


def face_image(seed=0):
    """A smooth synthetic test picture with texture (400 x 400)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:400, 0:400].astype(float)
    base = 120 + 60 * np.sin(xx / 23.0) * np.cos(yy / 31.0)
    noise = rng.normal(0, 6, (400, 400))
    img = np.stack([base + noise, 0.8 * base + 20, 0.6 * base + 30 - noise], -1)
    return np.clip(img, 0, 255).astype(np.uint8)


# --- a fake batch pipeline (tests of facegen.tools.batch and the CLI) ------------------------

SHIFTS = {"happy": 3, "sad": 7, "angry": 11}


class FakePipeline:
    """Stands in for analyze + generate (picklable, importable by spawned workers)."""

    def __init__(self, delay: float = 0.0, fail_on=(), raise_on=(), crash_on=()):
        self.delay = delay
        self.fail_on, self.raise_on, self.crash_on = set(fail_on), set(raise_on), set(crash_on)

    def check(self, expressions):
        unknown = [e for e in expressions if e not in SHIFTS]
        if unknown:
            raise InvalidParamsError(f"unknown expression(s) {', '.join(unknown)}")

    def fingerprint(self) -> str:
        return "fake-1"

    def prepare(self, image, job):
        name = Path(job.rel).name
        if name in self.crash_on:
            os._exit(3)  # a worker that dies (segfault, OOM killer)
        if name in self.fail_on:
            raise FaceNotFoundError("no face in this test image; use a photo", reason="test")
        if name in self.raise_on:
            raise RuntimeError("boom")
        return int(image[0, 0, 0])

    def render(self, image, state, expression, intensity):
        if self.delay:
            time.sleep(self.delay)
        return expected(image, expression)


def expected(image: np.ndarray, expression: str) -> np.ndarray:
    return np.roll(image, SHIFTS[expression], axis=1)


def make_inputs(root: Path, n: int, *, sub: str = "", seed: int = 0) -> list[Path]:
    rng = np.random.default_rng(seed)
    paths = []
    for i in range(n):
        p = root / sub / f"face{i:02d}.png"
        facegen.save_image(p, rng.integers(0, 256, (24, 32, 3), dtype=np.uint8))
        paths.append(p)
    return paths


def manifest_rows(out: Path) -> list[dict[str, str]]:
    with open(out / "manifest.csv", newline="") as fh:
        return list(csv.DictReader(fh))


# --- the workbench on a synthetic face (AppTest) ----------------------------------------------

WORKBENCH_APP = REPO / "workbench" / "app.py"
#: the synthetic face the page tests open (with its true points)
WORKBENCH_FACE = "easy/easy_0003"


def open_page(page: str, **session):
    """The workbench's ``app_pages/<page>.py`` under AppTest, on :data:`WORKBENCH_FACE` with
    its true points, ``session`` set in the session state first."""
    from streamlit.testing.v1 import AppTest

    at = AppTest.from_file(str(WORKBENCH_APP), default_timeout=120)
    at.switch_page("app_pages/input.py")
    at.run()
    try:
        at.button(key=f"pick.{WORKBENCH_FACE}").click().run()
    except KeyError:
        pytest.skip(f"data_synthetic/{WORKBENCH_FACE} is not in this checkout")
    at.checkbox(key="use_truth").check().run()
    for k, v in session.items():
        at.session_state[k] = v
    at.switch_page(f"app_pages/{page}.py").run()
    assert not at.exception, [e.value for e in at.exception]
    return at


# --- a real browser (tests/test_browser*.py, the load tests) ----------------------------------

def require_browser() -> None:
    """Skip (or fail, with FACEGEN_REQUIRE_BROWSER=1) unless Debian's chromium and Playwright
    are there: workbench/browser.py's own check."""
    if str(REPO / "workbench") not in sys.path:
        sys.path.insert(0, str(REPO / "workbench"))
    import browser as wb

    wb.require_browser()
