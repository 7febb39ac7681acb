"""The report's rule for which checkpoints count as meeting PID2, and how the admitted ones
rank: one home, read by the report (``quadsweep.dashboards.tables``) and by a trial's falsification
step (``eval.falsify``), which searches the admitted checkpoints' worst cases."""

from __future__ import annotations

import math
from dataclasses import dataclass

from quadsweep.store import schema as S

OK = (S.OK_RISE, S.OK_OFFSET, S.OK_OVERSHOOT)


def num(v) -> float:
    return -math.inf if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


@dataclass(frozen=True)
class SelectionRule:
    """Which checkpoints count as meeting PID2, and how the admitted ones are ranked."""

    overshoot_margin: float = 5.0  # OK points an admitted network may be below PID2's OK overshoot
    chatter_ratio: float = 2.0  # at most this many times PID2's chatter (when both are known)

    def admits(self, row: dict, pid2: dict | None) -> bool:
        if pid2 is None:
            return False
        chatter, ref = num(row.get(S.CHATTER)), num(pid2.get(S.CHATTER))
        smooth = chatter == -math.inf or ref == -math.inf or chatter <= self.chatter_ratio * ref
        return (
            num(row[S.OK_RISE]) >= num(pid2[S.OK_RISE])
            and num(row[S.OK_OFFSET]) >= num(pid2[S.OK_OFFSET])
            and num(row[S.OK_OVERSHOOT]) >= num(pid2[S.OK_OVERSHOOT]) - self.overshoot_margin
            and smooth
        )

    @staticmethod
    def score(row: dict) -> tuple[float, float]:
        """The ranking: the STL score (mean of the three OK columns), then OK rise."""
        ok = [num(row[k]) for k in OK]
        return (sum(ok) / 3, ok[0])

    def describe(self) -> str:
        return (
            "best network: the checkpoints that meet or exceed PID2 on OK rise and OK offset, "
            f"are at most {self.overshoot_margin:g} points below its OK overshoot and chatter at "
            f"most {self.chatter_ratio:g}x as much, under the same test condition; ranked by STL "
            "score (the mean of the three OK columns), then OK rise"
        )


RULE = SelectionRule()
