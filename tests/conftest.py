"""Shared fixtures (no test module imports another; plain builders are in tests/helpers.py).
Tests never need ../shared: those that read it skip when it is absent."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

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


@pytest.fixture(scope="module")
def two_faces():
    """Two synthetic people side by side (the right one a bit smaller), with their truth
    (tests of facegen.analysis.candidates and of batch's ``faces=``)."""
    from facegen.tools.synthetic import render_face

    a = render_face(3, width=480, height=600)
    b = render_face(8, width=480, height=600, face_width_frac=0.36)
    img = np.hstack([a.image, b.image])
    pts_b = b.points.translated({n: (480.0, 0.0) for n in b.points})
    return img, a.points, pts_b
