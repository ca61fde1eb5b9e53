"""Running means of the losses between two train records."""

from __future__ import annotations


class LossMeter:
    def __init__(self) -> None:
        self._sums: dict[str, float] = {}
        self._counts: dict[str, int] = {}

    def add(self, **values: float) -> dict[str, float]:
        for name, value in values.items():
            self._sums[name] = self._sums.get(name, 0.0) + value
            self._counts[name] = self._counts.get(name, 0) + 1
        return values

    def pop_means(self) -> dict[str, float]:
        """The mean of each loss since the last call (losses not updated since are left out)."""
        means = {name: total / self._counts[name] for name, total in self._sums.items()}
        self._sums.clear()
        self._counts.clear()
        return means
