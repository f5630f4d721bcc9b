"""The power figures on the results pages are the ones the code draws from the committed store."""

from __future__ import annotations

from pathlib import Path

from sonic_rgc.results import load_sweep
from sonic_rgc.results.power import power_rows

REPO = Path(__file__).resolve().parents[1]
STORE = REPO / "docs" / "results" / "figure2-v2"
POWER_MD = STORE / "figures" / "power.md"


def table_rows(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("| sonic1-split")]


def test_the_committed_power_table_is_what_the_store_gives() -> None:
    drawn = {tuple(cell.strip() for cell in row.split("|")[1:8]) for row in table_rows(POWER_MD.read_text())}
    rows = power_rows(load_sweep(STORE), candidates=[5])  # the cheap columns; the same seed as the draw
    assert len(rows) == len(drawn) == 12
    for row in rows:
        cells = (row.split, row.level_set, row.label, str(row.agents), f"{row.mean:,.0f}",
                 f"{row.sd:,.0f} ({row.cv:.2f})", f"{row.power_here:.2f}")  # fmt: skip
        assert cells in drawn


def test_learning_md_quotes_the_drawn_held_out_rows() -> None:
    drawn = table_rows(POWER_MD.read_text())
    page = (REPO / "docs" / "results" / "learning.md").read_text()
    section = page[page.index("## 6. Power") : page.index("## The targets")]
    quoted = [row for row in table_rows(section) if row.count("|") > 5]
    assert quoted == [row for row in drawn if "| test |" in row]
