"""mesh.file_stamp: a source's hash is remembered only under the stamp it was read with, never
served for a changed file (same size, mtime set back, replaced by rename), and a racy file is read again."""
from __future__ import annotations

import hashlib
import os
import time

import pytest

from lazyrig.mesh import file_stamp
from lazyrig.mesh.file_stamp import remembered_sha256


class Owner:
    """A stand-in prepared mesh (weakly referable, as the memo needs)."""


@pytest.fixture
def reads(monkeypatch):
    """Counts the files actually read and hashed."""
    count = []
    real = file_stamp._sha256_of
    monkeypatch.setattr(file_stamp, "_sha256_of", lambda fd: count.append(fd) or real(fd))
    return count


def _write(path, data: bytes) -> None:
    with open(path, "wb") as handle:
        handle.write(data)


def _later() -> None:
    """Past the coarse clock's tick, so that a change's ctime differs from the one before."""
    time.sleep(0.05)


def test_an_old_unchanged_file_is_hashed_once(tmp_path, monkeypatch, reads):
    monkeypatch.setattr(file_stamp, "RACY_NS", -10**15)  # as if changed long before: trusted at once
    src, owner = tmp_path / "a.obj", Owner()
    _write(src, b"v 0 0 0\n")
    first = remembered_sha256(owner, src)
    assert first == hashlib.sha256(b"v 0 0 0\n").hexdigest()
    assert remembered_sha256(owner, src) == first and len(reads) == 1
    assert remembered_sha256(Owner(), src) == first and len(reads) == 2  # another owner: its own read


def test_a_changed_file_of_the_same_size_and_mtime_is_read_again(tmp_path, monkeypatch, reads):
    monkeypatch.setattr(file_stamp, "RACY_NS", -10**15)
    src, owner = tmp_path / "a.obj", Owner()
    _write(src, b"v 0 0 0\n")
    before = os.stat(src)
    remembered_sha256(owner, src)
    _later()
    _write(src, b"v 1 0 0\n")
    os.utime(src, ns=(before.st_atime_ns, before.st_mtime_ns))  # mtime set back: ctime still moves
    assert remembered_sha256(owner, src) == hashlib.sha256(b"v 1 0 0\n").hexdigest()
    assert len(reads) == 2


def test_a_file_replaced_by_rename_is_read_again(tmp_path, monkeypatch, reads):
    monkeypatch.setattr(file_stamp, "RACY_NS", -10**15)
    src, other, owner = tmp_path / "a.obj", tmp_path / "b.obj", Owner()
    _write(src, b"v 0 0 0\n")
    remembered_sha256(owner, src)
    _write(other, b"v 2 0 0\n")
    os.replace(other, src)
    assert remembered_sha256(owner, src) == hashlib.sha256(b"v 2 0 0\n").hexdigest()


def test_a_file_changed_just_before_it_was_hashed_is_read_every_time(tmp_path, reads):
    src, owner = tmp_path / "a.obj", Owner()
    _write(src, b"v 0 0 0\n")  # just written: within RACY_NS of the hash, so never trusted
    digest = remembered_sha256(owner, src)
    assert remembered_sha256(owner, src) == digest and len(reads) == 2


def test_a_missing_file_raises_oserror(tmp_path):
    with pytest.raises(OSError):
        remembered_sha256(Owner(), tmp_path / "gone.obj")


def test_no_stamp_is_trusted_where_ctime_is_not_the_change_time(tmp_path, monkeypatch, reads):
    monkeypatch.setattr(file_stamp, "RACY_NS", -10**15)
    monkeypatch.setattr(file_stamp, "CTIME_IS_CHANGE_TIME", False)  # Windows: st_ctime is the creation time
    src, owner = tmp_path / "a.obj", Owner()
    _write(src, b"v 0 0 0\n")
    remembered_sha256(owner, src)
    remembered_sha256(owner, src)
    assert len(reads) == 2


def _prepared_copy(tmp_path):
    """The procedural mannequin written to tmp_path and prepared (its bytes read and hashed once):
    no shared data needed, so the tests run anywhere."""
    from lazyrig.mesh.prepare import prepare_mesh
    from lazyrig.sample import write_sample

    src = write_sample(tmp_path)["mesh"]
    return src, prepare_mesh(src)


def test_a_prepared_mesh_hands_its_hash_to_the_export_check(tmp_path, monkeypatch, reads):
    """prepare read and hashed the settled source: the export's check trusts that hash under the
    stamp it was read under (no second read), and a file changed since is read again."""
    monkeypatch.setattr(file_stamp, "RACY_NS", -10**15)
    src, prepared = _prepared_copy(tmp_path)
    assert remembered_sha256(prepared, prepared.source_path) == prepared.sha256 and len(reads) == 0
    _later()
    with open(src, "ab") as handle:
        handle.write(b"# changed\n")
    assert remembered_sha256(prepared, prepared.source_path) != prepared.sha256 and len(reads) == 1


def test_a_just_written_source_is_hashed_again_by_the_export_check(tmp_path, reads):
    """A source changed within RACY_NS of prepare's read: its stamp is not trusted, so the check reads it."""
    src, prepared = _prepared_copy(tmp_path)
    assert remembered_sha256(prepared, prepared.source_path) == prepared.sha256 and len(reads) == 1
