"""Shared fixtures and helpers (no test module imports another). Tests never need ../shared:
those that read it skip when it is absent."""

from __future__ import annotations

import csv
import json
import os
import time
from pathlib import Path

import numpy as np
import pytest

import facegen
from facegen.errors import FaceNotFoundError, InvalidParamsError
from facegen.points import FeaturePoints

try:  # the property tests' profiles (tests/test_properties.py); registered here because
    from hypothesis import HealthCheck, settings  # --hypothesis-profile loads before collection
except ImportError:  # pragma: no cover - hypothesis is in the dev extra
    pass
else:
    _quiet = [HealthCheck.too_slow, HealthCheck.data_too_large]
    #: default: a few examples per property, the whole file well under a minute
    settings.register_profile("ci", max_examples=12, deadline=None, derandomize=True,
                              suppress_health_check=_quiet, print_blob=True)
    #: pytest tests/test_properties.py --hypothesis-profile=long
    settings.register_profile("long", max_examples=400, deadline=None,
                              suppress_health_check=_quiet, print_blob=True)
    settings.load_profile("ci")

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"
ASTRONAUT_REF = SHARED / "reference" / "astronaut_ibug68.json"
DEV_FACES = SHARED / "dev_faces"
SYNTHETIC = REPO / "data_synthetic"


@pytest.fixture(scope="session")
def astronaut() -> np.ndarray:
    from facegen.data import default_face

    return default_face()


@pytest.fixture(scope="session")
def astronaut_ref68() -> np.ndarray:
    if not ASTRONAUT_REF.exists():
        pytest.skip("../shared/reference is absent")
    return np.asarray(json.loads(ASTRONAUT_REF.read_text())["points68"], dtype=float)


@pytest.fixture(scope="session")
def dev_faces() -> list[tuple[Path, np.ndarray]]:
    if not DEV_FACES.exists():
        pytest.skip("../shared/dev_faces is absent")
    out = []
    for ref in sorted(DEV_FACES.glob("*.ibug68.json")):
        img = ref.with_name(ref.name.replace(".ibug68.json", ".jpg"))
        out.append((img, np.asarray(json.loads(ref.read_text())["points68"], dtype=float)))
    return out


@pytest.fixture
def artifacts() -> Path:
    """Where tests leave pictures for people to look at (test-artifacts/, git-ignored)."""
    d = REPO / "test-artifacts"
    d.mkdir(exist_ok=True)
    return d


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
