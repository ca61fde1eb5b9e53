"""The metrics tailer reads only appended bytes, waits for half-written lines, and serves old records by seek."""

from __future__ import annotations

import json

from app.jobs.cursor import Cursor
from app.jobs.tailer import MetricsTail


def _line(seq: int) -> bytes:
    return (json.dumps({"seq": seq, "kind": "train", "step": seq * 10, "time": 0.0}) + "\n").encode()


def test_tail_waits_for_a_half_written_line_and_reads_old_records_from_the_file(tmp_path):
    path = tmp_path / "metrics.jsonl"
    path.write_bytes(b"".join(_line(i) for i in range(1, 21)) + _line(21)[:7])
    tail = MetricsTail(tmp_path, keep=4)
    assert [r["seq"] for r in tail.poll()] == list(range(1, 21))
    with open(path, "ab") as f:
        f.write(_line(21)[7:] + _line(22))
    assert [r["seq"] for r in tail.poll()] == [21, 22] and tail.poll() == []
    assert tail.max_step == 220 and tail.last_by_kind["train"]["seq"] == 22
    assert len(tail.recent) < 8  # only the newest records stay in memory
    assert [r["seq"] for r in tail.since(2, limit=3)] == [3, 4, 5]  # before the in-memory window: one seek
    assert [r["seq"] for r in tail.since(19)] == [20, 21, 22]
    assert tail.since(22) == []


def test_tail_starts_over_when_the_file_is_replaced(tmp_path):
    (tmp_path / "metrics.jsonl").write_bytes(_line(1) + _line(2))
    tail = MetricsTail(tmp_path)
    tail.poll()
    (tmp_path / "new.jsonl").write_bytes(_line(1))
    (tmp_path / "new.jsonl").replace(tmp_path / "metrics.jsonl")
    assert [r["seq"] for r in tail.poll()] == [1] and tail.generation == 1


def test_cursor_round_trips_and_rejects_garbage():
    cursor = Cursor(57, {"3f2a9c01b2d4": 12, "demo-cheetah": 40})
    assert Cursor.parse(cursor.format()) == cursor
    for bad in ("", "57", "@x", "@1,job", "@1,a b:3", "@1,job:-2"):
        try:
            Cursor.parse(bad)
        except ValueError:
            continue
        raise AssertionError(f"accepted {bad!r}")
