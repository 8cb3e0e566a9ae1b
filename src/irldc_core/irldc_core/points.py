"""Demonstration points of the simulated-navigation study (ALGORITHM.md §11).

``A1…A8``: 100 steps at 20 %, 30 %, …, 90 % optimality (``A5`` = 60 %);
``B1…B10``: 10, 20, …, 100 steps at 100 % (``B2`` = 20 steps); ``C``: none.
"""

from __future__ import annotations

import re
from typing import NamedTuple


class DemoPoint(NamedTuple):
    name: str
    steps: int
    optimality: float


def parse_point(name) -> DemoPoint:
    text = str(name).strip().upper()
    if text == "C":
        return DemoPoint("C", 0, 1.0)
    m = re.fullmatch(r"([AB])(\d+)", text)
    if m:
        i = int(m.group(2))
        if m.group(1) == "A" and 1 <= i <= 8:
            return DemoPoint(text, 100, round(0.1 * (i + 1), 10))
        if m.group(1) == "B" and 1 <= i <= 10:
            return DemoPoint(text, 10 * i, 1.0)
    raise ValueError(f"demonstration point {name!r}: expected A1..A8, B1..B10 or C")


ALL_A = tuple(f"A{i}" for i in range(1, 9))
ALL_B = tuple(f"B{i}" for i in range(1, 11))
