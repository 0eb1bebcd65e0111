"""Copy the benchmarks' results into the README and the docs, where they quote them.

    python scripts/sync_results.py          # rewrite every quote from its fragment
    python scripts/sync_results.py --check  # change nothing; exit 1 listing stale quotes

A benchmark writes ``benchmarks/results/<name>.md`` with fragments,
``<!-- begin NAME -->...<!-- end NAME -->`` (benchmarks/_results.py). The README and
docs/*.md quote one as ``<!-- from <name>.md#NAME -->...<!-- /from -->``; this script puts
the fragment's text between those markers, and tests/test_docs.py fails when a quote is
stale or names a fragment that does not exist. So a figure quoted in the docs is always the
last figure its benchmark wrote: run the benchmark, then this script, and commit all three.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

FRAGMENT = re.compile(r"<!-- begin (?P<name>[\w.-]+) -->(?P<text>.*?)<!-- end (?P=name) -->", re.S)
QUOTE = re.compile(
    r"<!-- from (?P<file>[\w.-]+\.md)#(?P<name>[\w.-]+) -->(?P<text>.*?)<!-- /from -->", re.S
)


def documents(root: Path = ROOT) -> list[Path]:
    """The files that may quote results: the README and docs/*.md."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def fragments(results: Path = RESULTS) -> dict[tuple[str, str], str]:
    """Every fragment of every results file, by ``(file name, fragment name)``."""
    out = {}
    for path in sorted(results.glob("*.md")):
        for m in FRAGMENT.finditer(path.read_text()):
            out[(path.name, m["name"])] = m["text"]
    return out


def synced(text: str, frags: dict[tuple[str, str], str]) -> tuple[str, list[str]]:
    """``text`` with each quote replaced by its fragment, and the quotes naming none."""
    missing = []

    def fill(m: re.Match) -> str:
        key = (m["file"], m["name"])
        if key not in frags:
            missing.append(f"{m['file']}#{m['name']}")
            return m[0]
        return f"<!-- from {key[0]}#{key[1]} -->{frags[key]}<!-- /from -->"

    return QUOTE.sub(fill, text), missing


def stale(root: Path = ROOT, results: Path = RESULTS) -> list[str]:
    """One line per document whose quotes differ from their fragments or name none."""
    frags = fragments(results)
    problems = []
    for doc in documents(root):
        text = doc.read_text()
        new, missing = synced(text, frags)
        name = doc.relative_to(root)
        problems += [f"{name}: quotes {m}, which no results file holds" for m in missing]
        if new != text:
            n = sum(a != b for a, b in zip(QUOTE.findall(text), QUOTE.findall(new), strict=True))
            problems.append(f"{name}: {n} quote(s) differ from benchmarks/results")
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Copy benchmark results into the docs.")
    ap.add_argument("--check", action="store_true", help="change nothing; exit 1 if stale")
    args = ap.parse_args(argv)
    problems = stale()
    if args.check:
        for p in problems:
            print(p, file=sys.stderr)
        return 1 if problems else 0
    frags = fragments()
    for doc in documents():
        text = doc.read_text()
        new, missing = synced(text, frags)
        for m in missing:
            print(f"{doc.relative_to(ROOT)}: no fragment {m}", file=sys.stderr)
        if new != text:
            doc.write_text(new)
            print(f"updated {doc.relative_to(ROOT)}")
    return 1 if any("which no results file holds" in p for p in problems) else 0


if __name__ == "__main__":
    raise SystemExit(main())
