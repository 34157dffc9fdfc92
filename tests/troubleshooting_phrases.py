"""Messages found in wdail_np/docs/troubleshooting.md by their own words (tests/test_hostile*.py)."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def missing(messages) -> tuple[list[str], list[str]]:
    """(the phrases no module of the package says, the phrases troubleshooting.md does not hold)."""
    code = "".join(p.read_text(encoding="utf-8") for p in (ROOT / "wdail_np").rglob("*.py"))
    page = (ROOT / "wdail_np" / "docs" / "troubleshooting.md").read_text(encoding="utf-8")
    return [m for m in messages if m not in code], [m for m in messages if m not in page]
