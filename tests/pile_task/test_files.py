"""pile_task.files: atomic writes, content hashes."""

from pile_task.files import file_sha256, package_version, sha256_hex, write_atomic


def test_atomic_write_text_bytes_and_unchanged(tmp_path):
    p = tmp_path / "a" / "f.json"
    write_atomic(p, "héllo")
    assert p.read_text(encoding="utf-8") == "héllo" and file_sha256(p) == sha256_hex("héllo".encode())
    write_atomic(p, b"\x00\x01")
    assert p.read_bytes() == b"\x00\x01"
    t = p.stat().st_mtime_ns
    write_atomic(p, b"\x00\x01", skip_unchanged=True)  # the same content: the file is left alone
    assert p.stat().st_mtime_ns == t
    assert sorted(x.name for x in p.parent.iterdir()) == ["f.json"]  # no temporary left behind
    assert file_sha256(None) is None and file_sha256(tmp_path / "none") is None
    assert isinstance(package_version(), str)
