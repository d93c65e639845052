"""Collects every `summary.json` under a results directory into `REPORT.md`: for each experiment a
table of the paper's figure next to ours (keys `paper_<name>` paired with `<name>`), then the other
scalar results, then links to the PNG files. Values the set-up fixes (the summary's
`by_construction` entries) are marked † and explained under the tables with the parameter that
sets them and their contrast; the summary's `deviations_from_paper` follow as a table."""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def fmt(v: Any) -> str:
    """A value of the report: floats to 4 digits, short number lists in parentheses."""
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list) and len(v) <= 6 and all(isinstance(x, (int, float)) for x in v):
        return "(" + ", ".join(fmt(float(x)) for x in v) + ")"
    return str(v)


def by_construction(data: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The summary's `by_construction` entries by key (a list of {key, set_by, reason, contrast},
    or a list of strings, which name no key)."""
    out: dict[str, dict[str, Any]] = {}
    for b in data.get("by_construction") or []:
        if isinstance(b, dict) and isinstance(b.get("key"), str):
            out[b["key"]] = b
    return out


def cell(s: Any) -> str:
    """Text for a table cell (no line breaks or pipes)."""
    return str(s).replace("|", "/").replace("\n", " ")


def section(path: Path) -> str:
    """The REPORT.md section of one experiment's summary.json."""
    data = json.loads(path.read_text())
    name = path.parent.name
    lines = [f"## {name}", ""]
    fixed = by_construction(data)

    def mark(k: str) -> str:
        return f"{k} †" if k in fixed else k

    paper = {k[len("paper_"):]: v for k, v in data.items() if k.startswith("paper_")}
    if paper:
        lines += ["| quantity | paper | ours |", "|---|---|---|"]
        for k, v in paper.items():
            lines.append(f"| {mark(k)} | {fmt(v)} | {fmt(data.get(k, 'n/a'))} |")
        lines.append("")
    rest = {k: v for k, v in data.items() if not k.startswith("paper_") and k not in paper
            and isinstance(v, (int, float, str, bool, list)) and len(str(v)) < 200}
    if rest:
        lines += ["| result | value |", "|---|---|"]
        lines += [f"| {mark(k)} | {fmt(v)} |" for k, v in rest.items()]
        lines.append("")
    if fixed:
        lines += ["† Set by the set-up, not a result:", ""]
        for k, b in fixed.items():
            c = b.get("contrast") or {}
            contrast = f"; contrast {c.get('key')} = {fmt(c.get('value'))}" if c.get("key") else ""
            lines.append(f"- `{k}` = {fmt(b.get('value'))}: set by {b.get('set_by', '?')} "
                         f"({b.get('reason', '')}){contrast}")
        lines.append("")
    notes = [b for b in data.get("by_construction") or [] if isinstance(b, str)]
    if notes:
        lines += ["Set by the set-up:", ""] + [f"- {n}" for n in notes] + [""]
    devs = [d for d in data.get("deviations_from_paper") or [] if isinstance(d, dict)]
    if devs:
        lines += ["| deviation from the paper | paper | ours | why | effect |", "|---|---|---|---|---|"]
        lines += [f"| {cell(d.get('what', ''))} | {cell(d.get('paper', ''))} | {cell(d.get('ours', ''))} | "
                  f"{cell(d.get('why', ''))} | {cell(d.get('effect', ''))} |" for d in devs]
        lines.append("")
    for png in sorted(path.parent.glob("*.png")):
        lines.append(f"![{png.stem}]({png.relative_to(path.parent.parent)})")
    lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """report.py's command line: ``report.py [RESULTS_DIR]`` (default results)."""
    args = sys.argv[1:] if argv is None else argv
    root = Path(args[0] if args else "results")
    summaries = sorted(root.glob("*/summary.json"))
    text = "# cdmp: the paper's experiments, reproduced\n\n" + "\n".join(section(p) for p in summaries)
    (root / "REPORT.md").write_text(text)
    print(f"[report] {root / 'REPORT.md'} ({len(summaries)} experiments)")
    return 0


