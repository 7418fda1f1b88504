"""The golden outputs of tests/golden/record.py, recomputed: points, maps and images unchanged.

A change meant to keep behaviour (moving modules, one helper for a repeated piece) must leave
every entry bit-identical. A change meant to alter results re-records the file
(``python tests/golden/record.py``) in the same commit and says why.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent / "golden"
_spec = importlib.util.spec_from_file_location("golden_record", HERE / "record.py")
record = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(record)

GOLDEN = json.loads((HERE / "outputs.json").read_text())
FACES = dict(record.faces())


def _keys() -> list[str]:
    keys = [k for k in GOLDEN if not k.startswith("dev/")]
    return keys + [k for k in GOLDEN if k.startswith("dev/") and k in FACES]


def _diff(want, got, path="") -> list[str]:
    if isinstance(want, dict) and isinstance(got, dict):
        out = [f"{path}/{k}: missing" for k in want.keys() - got.keys()]
        out += [f"{path}/{k}: new" for k in got.keys() - want.keys()]
        for k in want.keys() & got.keys():
            out += _diff(want[k], got[k], f"{path}/{k}")
        return out
    return [] if want == got else [f"{path}: {want!r} -> {got!r}"]


def test_every_stored_face_is_recomputed():
    """The synthetic sets and the astronaut are always there; a wrong glob would miss some."""
    assert sum(k.startswith("synthetic/") for k in GOLDEN) == 40
    assert "astronaut" in GOLDEN
    assert all(k in FACES for k in GOLDEN if not k.startswith("dev/"))


@pytest.mark.slow
@pytest.mark.parametrize("key", _keys())
def test_outputs_are_bit_identical(key):
    got = record.record_face(FACES[key])
    diffs = _diff(GOLDEN[key], got)
    assert not diffs, f"{key}: {len(diffs)} differences, first: " + "; ".join(diffs[:5])
