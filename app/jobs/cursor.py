"""The SSE event id: a cursor that says everything a stream has delivered.

Format: ``@<rev>`` then ``,<job_id>:<seq>`` for each job of the stream, e.g. ``@57,3f2a9c01b2d4:12,demo-cheetah:40``.
``rev`` is the job store's revision of the last job-state event sent (every job change takes the next global
revision, so "every job whose revision is above rev" is exactly what a reconnecting client missed); ``seq`` is
the last metric record sent for that job (seqs are the run folder's own, so they survive server restarts). A
stream resumed from its last event id therefore sends nothing twice and loses nothing.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

JOB_ID = r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}"
_ITEM = re.compile(rf"({JOB_ID}):(\d{{1,15}})")
MAX_LENGTH = 8192


@dataclass
class Cursor:
    rev: int = 0
    seqs: dict[str, int] = field(default_factory=dict)

    def format(self) -> str:
        return "@" + str(self.rev) + "".join(f",{job}:{seq}" for job, seq in self.seqs.items())

    @classmethod
    def parse(cls, text: str) -> Cursor:
        """Parse an event id; raises ``ValueError`` on anything else."""
        text = text.strip()
        if len(text) > MAX_LENGTH or not text.startswith("@"):
            raise ValueError("an event id of this stream looks like '@57,<job>:12'")
        head, *items = text[1:].split(",")
        if not head.isdigit() or len(head) > 15:
            raise ValueError("an event id starts with '@' and a revision number")
        seqs: dict[str, int] = {}
        for item in items:
            match = _ITEM.fullmatch(item)
            if match is None:
                raise ValueError(f"bad cursor item {item[:80]!r}; expected '<job>:<seq>'")
            seqs[match.group(1)] = int(match.group(2))
        return cls(int(head), seqs)
