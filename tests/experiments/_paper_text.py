"""The papers' tables read from their text (``../shared/papers`` beside the checkout).

The transcription tests compare each paper package's ``PAPER`` with the tables in the
paper itself, so no test holds a second copy of the paper's numbers. ``MODELFREE_PAPERS``
names another folder; where neither exists the tests skip and say where they looked.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

PAPERS = Path(
    os.environ.get("MODELFREE_PAPERS", Path(__file__).resolve().parents[3] / "shared" / "papers")
)
CAO_TAN_2025 = "cao-tan-2025-mfapc-piezo-stage.txt"
WANG_2024 = "wang-2024-mfac-3dof-helicopter.txt"


def table(paper: str, caption: str) -> list[list[str]]:
    """The rows (tab-separated cells) of the first table after the line ``caption``."""
    path = PAPERS / paper
    if not path.exists():
        pytest.skip(f"the papers' text is not at {PAPERS} (set MODELFREE_PAPERS)")
    lines = path.read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip() == caption)
    rows: list[list[str]] = []
    for line in lines[start + 1 :]:
        if "\t" in line:
            rows.append(line.split("\t"))
        elif rows:
            break
    return rows[1:]  # without the header row


def number(cell: str) -> float:
    """A table cell as a float: "8.3%", "5 s", "<0.018 4" (digits grouped by a space)."""
    text = cell.replace("\u2212", "-").strip().lstrip("<").rstrip("%").removesuffix(" s")
    return float(re.sub(r"(?<=\d) (?=\d)", "", text))


def interval(cell: str) -> list[float]:
    """A cell "[-0.08, 0.07]" as a list of floats."""
    return [number(part) for part in cell.strip().strip("[]").split(",")]
