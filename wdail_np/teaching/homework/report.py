"""The report card: a row per function, what it printed shortened under it, and the count."""
from __future__ import annotations

import textwrap

from .engine import Result

OUTPUT_LINES = 4
"""Lines of a function's printed output shown under it in the report card."""


def shorten_output(text: str, lines: int = OUTPUT_LINES, width: int = 90) -> list[str]:
    """The first ``lines`` lines of ``text``, each cut at ``width`` characters, and a last line
    saying how much more there was."""
    rows = text.rstrip("\n").splitlines()
    dropped = rows.pop() if rows and rows[-1].startswith("... (") and rows[-1].endswith(" bytes more)") else None
    shown = [r if len(r) <= width else r[:width - 3] + "..." for r in rows[:lines]]
    if len(rows) > lines:
        shown.append(f"... ({len(rows) - lines} more lines" + (f", and {dropped[5:-1]} not kept)" if dropped else ")"))
    elif dropped:
        shown.append(dropped)
    return shown


def format_results(results: list[Result], width: int = 100) -> str:
    """The report card: one row per function (the diagnosis wrapped, what the function printed
    shortened under it), then the count of attempted and correct functions."""
    rows = [("chapter", "function", "status", "rel. error", "diagnosis")]
    for r in results:
        err = "-" if r.rel_error is None else f"{r.rel_error:.1e}"
        rows.append((r.chapter, r.name, r.status.upper() if r.status == "fail" else r.status, err, r.diagnosis))
    w = [max(len(row[i]) for row in rows) for i in range(4)]
    result_flags = {r.name: r.flags for r in results}
    lines = []
    for row, printed in zip(rows, [""] + [r.output for r in results]):
        head = "  ".join(c.ljust(w[i]) for i, c in enumerate(row[:4]))
        wrapped = textwrap.wrap(row[4], max(width - len(head) - 2, 30)) or [""]
        lines.append(f"{head}  {wrapped[0]}".rstrip())
        lines += [" " * (len(head) + 2) + more for more in wrapped[1:]]
        flagged = result_flags.get(row[1], ())
        if flagged:
            lines += [" " * (w[0] + 2) + "FLAG " + shorten_output(f, 1, max(width - w[0] - 7, 30))[0] for f in flagged]
        if printed:
            lines.append(" " * (w[0] + 2) + "printed:")
            lines += [" " * (w[0] + 4) + "| " + p for p in shorten_output(printed, width=max(width - w[0] - 6, 30))]
    attempted = sum(r.attempted for r in results)
    correct = sum(r.passed for r in results)
    lines += [f"NOTE {n}" for n in getattr(results, "notes", ())]
    lines.append(f"{attempted} of {len(results)} attempted, {correct} correct")
    return "\n".join(lines)
