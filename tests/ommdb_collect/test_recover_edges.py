"""Edges of collect recover that the other tests left open: each test names, in a comment, the
changed line of ommdb_collect/log/recover.py it catches (mutation testing, docs/mutation-
testing.md)."""

import pytest
from mcap.reader import SeekingReader
from mcap.records import Metadata
from mcap.stream_reader import StreamReader

from ommdb_collect.log import recover as recover_module
from ommdb_collect.log.errors import LogError
from tests.conftest import collect
from tests.ommdb_collect.mcap_read import read_raw
from tests.ommdb_collect.test_recover import complete_log, stream_read  # noqa: F401 (fixture)


def test_a_chunk_that_fails_its_crc_ends_the_recovery_there(complete_log, tmp_path):  # noqa: F811
    # recover.py:47 `validate_crcs=True` -> False: a chunk whose bytes do not match its CRC
    # (bit rot, a torn write) would be copied into the recovered log as if it were sound
    data = bytearray(complete_log.read_bytes())
    with complete_log.open("rb") as f:
        chunks = sorted(c.chunk_start_offset for c in SeekingReader(f).get_summary().chunk_indexes)
    # a Chunk record: opcode (1), length (8), start and end time (8 + 8), uncompressed size (8),
    # then the CRC of the uncompressed records (4)
    data[chunks[len(chunks) // 2] + 33] ^= 0x01
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    assert collect("recover", str(bad)).returncode == 0
    recovered, _, _ = read_raw(tmp_path / "bad.recovered.mcap")
    kept = sorted((t, r[0], r[1]) for t, rows in recovered.items() for r in rows)
    assert kept == stream_read(bad)  # the messages before the bad chunk, none of it or after
    # the middle chunk by index: the chunks before it kept, it and those after lost
    kept_share = len(kept) / len(stream_read(complete_log))
    assert 0.3 < kept_share < 0.7, kept_share


def _end_of_metadata(path, name) -> int:
    """The file offset just after the last metadata record called `name`."""
    with path.open("rb") as f:
        end = None
        for record in StreamReader(f, validate_crcs=True).records:
            if isinstance(record, Metadata) and record.name == name:
                end = f.tell()
    return end


@pytest.mark.parametrize("cut", ["in the footer", "after the simulated truth"])
def test_the_last_session_record_is_the_one_recovered(complete_log, tmp_path, cut):  # noqa: F811
    # recover.py:95 `sessions[-1]` -> `sessions[0]`, :96 `!= "true"` -> `<= "true"` (a session
    # that completed, with only its index lost, is not "cut off"), :93 `r.name == RECORD_NAME`
    # -> `>=` ("simulated-truth" > "session" taken for the session record)
    whole = complete_log.read_bytes()
    size = (
        len(whole) - 10
        if cut == "in the footer"
        else _end_of_metadata(complete_log, "simulated-truth")
    )
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(whole[:size])
    assert collect("recover", str(damaged)).returncode == 0
    _, original, _ = read_raw(complete_log)
    _, recovered, _ = read_raw(tmp_path / "damaged.recovered.mcap")
    if cut == "in the footer":
        assert original[-1]["completed"] == "true"
        assert recovered[-1] == original[-1]  # completed, end reason as recorded
    else:
        assert recovered[-1] == {**original[0], "end_reason": "recording; log cut off, recovered"}


def test_a_copy_that_cannot_even_be_created_is_one_error(complete_log, tmp_path, monkeypatch):  # noqa: F811
    # recover.py:65 `output.unlink(missing_ok=True)` -> `missing_ok=False`: when the open itself
    # fails (a folder it may not write in, a read-only file system) there is no half copy to
    # remove, and the unlink must not turn the one-line error into a FileNotFoundError
    log = tmp_path / "log.mcap"
    log.write_bytes(complete_log.read_bytes())

    def refuse(*_args, **_kwargs):  # reading the log still works; creating the copy does not
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(recover_module, "create_private", refuse)
    with pytest.raises(LogError, match=r"cannot write the recovered copy \(Permission denied\)"):
        recover_module.recover(log)
    assert not (tmp_path / "log.recovered.mcap").exists()
