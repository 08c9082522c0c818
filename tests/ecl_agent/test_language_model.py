"""The bundled language model: its weights are checked before use."""

from __future__ import annotations

import shutil

import pytest

from ecl_agent.language_model import (BUNDLED_SHA256, WEIGHTS_FILE, WeightsError,
                                      bundled_model_dir, file_sha256, verify_weights)


def test_bundled_weights_match_the_pinned_sha256():
    assert verify_weights(bundled_model_dir()).name == WEIGHTS_FILE


def test_altered_or_missing_weights_are_refused(tmp_path):
    src = bundled_model_dir() / WEIGHTS_FILE
    copy = tmp_path / WEIGHTS_FILE
    shutil.copyfile(src, copy)
    with open(copy, "r+b") as f:  # flip one byte in the middle
        f.seek(copy.stat().st_size // 2)
        b = f.read(1)
        f.seek(-1, 1)
        f.write(bytes([b[0] ^ 0xFF]))
    assert file_sha256(copy) != BUNDLED_SHA256
    with pytest.raises(WeightsError, match="does not match"):
        verify_weights(tmp_path)
    copy.unlink()
    with pytest.raises(WeightsError, match="missing"):
        verify_weights(tmp_path)
