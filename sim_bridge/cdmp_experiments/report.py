"""Collects every `summary.json` under a results directory into `REPORT.md`: for each experiment a
table of the paper's figure next to ours (keys `paper_<name>` paired with `<name>`), then the other
scalar results, then links to the PNG files."""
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


def section(path: Path) -> str:
    """The REPORT.md section of one experiment's summary.json."""
    data = json.loads(path.read_text())
    name = path.parent.name
    lines = [f"## {name}", ""]
    paper = {k[len("paper_"):]: v for k, v in data.items() if k.startswith("paper_")}
    if paper:
        lines += ["| quantity | paper | ours |", "|---|---|---|"]
        for k, v in paper.items():
            lines.append(f"| {k} | {fmt(v)} | {fmt(data.get(k, 'n/a'))} |")
        lines.append("")
    rest = {k: v for k, v in data.items() if not k.startswith("paper_") and k not in paper
            and isinstance(v, (int, float, str, bool, list)) and len(str(v)) < 200}
    if rest:
        lines += ["| result | value |", "|---|---|"]
        lines += [f"| {k} | {fmt(v)} |" for k, v in rest.items()]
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


