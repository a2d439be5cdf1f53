"""The one hash + manifest helper: datasets and checkpoints both read what it writes."""

import hashlib
import json

import pytest

from surrogate.errors import CheckpointError
from surrogate.manifest import (
    is_checkpoint_folder,
    sha256_file,
    sha256_json,
    verify_checkpoint_manifest,
    write_checkpoint_manifest,
    write_json,
)


def test_the_hash_of_a_large_file_is_hashlibs_and_of_a_config_is_its_sorted_json(tmp_path):
    data = bytes(range(256)) * 10_000  # several 1 MiB blocks
    (tmp_path / "f").write_bytes(data)
    assert sha256_file(tmp_path / "f") == hashlib.sha256(data).hexdigest()
    assert sha256_json({"b": 1, "a": [2]}) == sha256_json({"a": [2], "b": 1})
    assert sha256_json({"a": 1}) == hashlib.sha256(b'{"a": 1}').hexdigest()


def test_a_checkpoint_manifest_round_trips_and_catches_a_changed_file(tmp_path):
    (tmp_path / "model.pt").write_bytes(b"weights")
    assert not is_checkpoint_folder(tmp_path)
    write_checkpoint_manifest(tmp_path, ("model.pt",))
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["files"]["model.pt"] == {"sha256": hashlib.sha256(b"weights").hexdigest(), "bytes": 7}
    assert is_checkpoint_folder(tmp_path)
    verify_checkpoint_manifest(tmp_path, ("model.pt",))
    (tmp_path / "model.pt").write_bytes(b"weightz")
    with pytest.raises(CheckpointError, match="SHA-256 mismatch"):
        verify_checkpoint_manifest(tmp_path, ("model.pt",))
    with pytest.raises(CheckpointError, match="lists no SHA-256 for other.bin"):
        verify_checkpoint_manifest(tmp_path, ("other.bin",))


def test_json_is_written_whole_with_no_temporary_left(tmp_path):
    write_json(tmp_path / "m.json", {"x": [1, 2]})
    assert json.loads((tmp_path / "m.json").read_text()) == {"x": [1, 2]}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json"]
