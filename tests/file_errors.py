"""Test helper: a loader's one-line errors for a missing file and malformed ones."""

from __future__ import annotations

import pytest


def check_file_errors(load, error: type[Exception], tmp_path, cases) -> None:
    """``load(path)`` raises ``error`` matching the message of each case ``(file name, text
    written to it or None for a missing file, regex)``, in order, in ``tmp_path``."""
    for name, text, message in cases:
        path = tmp_path / name
        if text is not None:
            path.write_text(text)
        with pytest.raises(error, match=message):
            load(path)
