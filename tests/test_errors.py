"""facegen.errors.describe: one line for a person, bad input told apart from a bug."""

from __future__ import annotations

import pytest

from facegen.errors import FaceNotFoundError, FeatureNotFoundError, InvalidImageError, describe


def test_a_facegen_error_is_its_message_on_one_line():
    assert describe(FaceNotFoundError("no face\n  in this photo; use a photo")) == \
        "no face in this photo; use a photo"
    e = FeatureNotFoundError("eyes", "eye rule 1")
    assert describe(e) == str(e) and "\n" not in describe(e)
    assert describe(InvalidImageError("")) == "InvalidImageError"


def test_any_other_exception_is_called_an_internal_error():
    assert describe(RuntimeError("boom")) == "internal error: RuntimeError: boom"
    assert describe(KeyError()) == "internal error: KeyError"
    assert describe(ValueError(" two\nlines ")) == "internal error: ValueError: two lines"


@pytest.mark.parametrize("exc, want", [
    (FaceNotFoundError("no skin in this photo"), "No skin in this photo"),
    (RuntimeError("boom"), "Internal error: RuntimeError: boom"),
])
def test_as_a_sentence_it_starts_with_a_capital(exc, want):
    assert describe(exc, sentence=True) == want
