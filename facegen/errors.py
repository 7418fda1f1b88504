"""The one error hierarchy of facegen.

Every failure on bad input that leaves the public API is one of these. Each message says
what was wrong and what to do about it, in one line, so that the CLI can print it as it is
and the workbench can show it instead of a traceback.
"""

from __future__ import annotations

__all__ = [
    "FaceGenError",
    "FaceNotFoundError",
    "FeatureNotFoundError",
    "InvalidImageError",
    "InvalidParamsError",
    "MeshError",
    "describe",
]


class FaceGenError(Exception):
    """Root of every error facegen raises on bad input."""


class InvalidImageError(FaceGenError, ValueError):
    """The input is not a usable image: not an image, truncated, too large, wrong channels."""


class InvalidParamsError(FaceGenError, ValueError):
    """A parameter file or value is malformed or out of range."""


class FaceNotFoundError(FaceGenError):
    """No face region could be found (no skin, or no component that looks like a face)."""

    def __init__(self, message: str, *, reason: str = "", partial=None):
        super().__init__(message)
        #: short machine-readable reason, e.g. ``"no_skin"`` or ``"low_skin_ratio"``
        self.reason = reason
        #: the Analysis as far as it got (maps of the stages that ran), when available
        self.partial = partial


class FeatureNotFoundError(FaceGenError):
    """A facial feature could not be located.

    Attributes
    ----------
    feature : str
        The feature that was not found (``"eyes"``, ``"brows"``, ``"mouth"``, ``"nose"`` or a
        point name).
    rule : str
        The rule or step that gave up (``"eye rule 1"``, ``"lip mask empty"``...).
    partial : Analysis or None
        The analysis as far as it got, when available.
    """

    def __init__(self, feature: str, rule: str, message: str = "", *, partial=None):
        self.feature = feature
        self.rule = rule
        self.partial = partial
        text = message or f"could not locate the {feature}"
        super().__init__(f"{text} ({rule}); try a frontal, evenly lit photo or adjust the "
                         f"{feature} thresholds")


class MeshError(FaceGenError):
    """A displacement would fold a triangle or push a point off the image.

    Attributes
    ----------
    point : str or None
        The name of the point whose displacement is to blame.
    triangle : tuple of str or None
        The triangle that would fold.
    """

    def __init__(self, message: str, *, point: str | None = None, triangle=None):
        super().__init__(message)
        self.point = point
        self.triangle = triangle


def describe(exc: BaseException, *, sentence: bool = False) -> str:
    """What went wrong, in one line, for a person: the batch manifest's ``error`` column and
    the workbench's messages.

    A :class:`FaceGenError` is its message (which already says what to do); any other
    exception is a bug rather than bad input, and says so: ``"internal error: <type>:
    <message>"``. Runs of whitespace (newlines included) become one space; an exception
    without a message gives its type's name. ``sentence``: the first letter in capitals
    (the workbench shows the line on its own).

    >>> describe(FaceNotFoundError("no skin   in this photo"))
    'no skin in this photo'
    >>> describe(RuntimeError("boom"), sentence=True)
    'Internal error: RuntimeError: boom'
    """
    text = " ".join(str(exc).split())
    if isinstance(exc, FaceGenError):
        text = text or type(exc).__name__
    else:
        text = f"internal error: {type(exc).__name__}" + (f": {text}" if text else "")
    return text[:1].upper() + text[1:] if sentence else text
