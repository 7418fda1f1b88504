"""JSON in and out for the small files facegen reads and writes (params, points, expressions)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from facegen.errors import InvalidParamsError


def dump_json(data: Any, path: str | Path | None = None, *, indent: int = 2) -> str:
    """``data`` as JSON text; also written to ``path`` (with a final newline) when given."""
    text = json.dumps(data, indent=indent)
    if path is not None:
        Path(path).write_text(text + "\n")
    return text


def load_json(text_or_path: str | Path, *, what: str) -> Any:
    """Parse JSON from text or from a file.

    A ``Path``, or a string that does not start with ``{`` or ``[``, is read as a file path.
    ``what`` names the content in error messages ("parameters", "points"...). Raises
    :class:`InvalidParamsError` when the file cannot be read or the text is not JSON.
    """
    text = str(text_or_path)
    if isinstance(text_or_path, Path) or text.lstrip()[:1] not in ("{", "["):
        try:
            text = Path(text_or_path).read_text()
        except OSError as exc:
            raise InvalidParamsError(
                f"cannot read {what} from {text_or_path}: {exc.strerror or exc}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidParamsError(f"the {what} file is not valid JSON: {exc}") from None
