"""JSON-lines logs: durability per line, truncated-last-line repair, corruption errors."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from eval.logs import JsonlWriter, read_jsonl, repair_jsonl, to_jsonable


def test_roundtrip_numpy_and_nonfinite(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "log.jsonl"
    with JsonlWriter(path) as w:
        w.write({"a": np.int64(3), "b": np.float32(0.5), "c": np.arange(3), "p": tmp_path})
        w.write({"nan": float("nan"), "inf": np.inf, "ok": True, "flag": np.bool_(False)})
    recs = read_jsonl(path)
    assert recs == [
        {"a": 3, "b": 0.5, "c": [0, 1, 2], "p": str(tmp_path)},
        {"nan": None, "inf": None, "ok": True, "flag": False},
    ]
    # strict JSON: every line parses with the standard library, one object per line
    lines = path.read_text().splitlines()
    assert len(lines) == 2 and all(isinstance(json.loads(ln), dict) for ln in lines)


def test_to_jsonable_rejects_objects() -> None:
    with pytest.raises(TypeError, match="object"):
        to_jsonable({"x": object()})


def test_each_line_flushed_and_fsynced(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append(fd), real(fd)))
    path = tmp_path / "log.jsonl"
    w = JsonlWriter(path)
    w.write({"i": 0})
    # visible to another reader before close: the line was flushed
    assert read_jsonl(path) == [{"i": 0}]
    w.write({"i": 1})
    assert len(calls) == 2
    w.close()
    with pytest.raises(ValueError, match="closed"):
        w.write({"i": 2})


def test_appends_to_existing(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    with JsonlWriter(path) as w:
        w.write({"i": 0})
    with JsonlWriter(path) as w:
        w.write({"i": 1})
    assert [r["i"] for r in read_jsonl(path)] == [0, 1]


def test_truncated_last_line_tolerated_and_repaired(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    with JsonlWriter(path) as w:
        for i in range(3):
            w.write({"i": i, "pad": "x" * 10})
    data = path.read_bytes()
    path.write_bytes(data[:-7])  # killed in the middle of writing the last line
    assert [r["i"] for r in read_jsonl(path)] == [0, 1]
    assert path.read_bytes() == data[:-7]  # reading alone does not modify the file
    # reopening for append repairs first, so the new line does not follow a partial one
    with JsonlWriter(path) as w:
        w.write({"i": 9})
    assert [r["i"] for r in read_jsonl(path)] == [0, 1, 9]
    assert path.read_text().count("\n") == 3


def test_last_line_without_newline_kept_and_newline_added(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    path.write_text('{"i": 0}\n{"i": 1}')
    assert repair_jsonl(path) == 2
    assert path.read_text() == '{"i": 0}\n{"i": 1}\n'


def test_corrupt_middle_line_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    path.write_text('{"i": 0}\n{"i": 1\n{"i": 2}\n')
    with pytest.raises(ValueError, match=r"log\.jsonl: line 2"):
        read_jsonl(path)
    with pytest.raises(ValueError, match="line 2"):
        JsonlWriter(path)  # never append to a corrupt file


def test_non_object_middle_line_is_corrupt(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    path.write_text('{"i": 0}\n[1, 2]\n\n{"i": 2}\n')
    with pytest.raises(ValueError, match="line 2"):
        read_jsonl(path)


def test_blank_lines_skipped_and_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    path.write_text('\n{"i": 0}\n\n')
    assert read_jsonl(path) == [{"i": 0}]
    assert repair_jsonl(tmp_path / "absent.jsonl") == 0
    with pytest.raises(FileNotFoundError):
        read_jsonl(tmp_path / "absent.jsonl")


def test_complete_bad_last_line_is_corruption_not_truncation(tmp_path: Path) -> None:
    # A killed write never ends with its newline (the last byte written): a bad last line that
    # has one is a damaged complete record, and cutting it off would lose it silently.
    path = tmp_path / "log.jsonl"
    path.write_text('{"i": 0}\n{"i": 1, "x": tru}\n')
    before = path.read_bytes()
    with pytest.raises(ValueError, match=r"log\.jsonl: line 2"):
        read_jsonl(path, repair=True)
    with pytest.raises(ValueError, match="line 2"):
        JsonlWriter(path)
    assert path.read_bytes() == before  # nothing cut off
    path.write_text('{"i": 0}\n[1]\n')  # a complete line that is not an object
    with pytest.raises(ValueError, match="line 2"):
        read_jsonl(path)
