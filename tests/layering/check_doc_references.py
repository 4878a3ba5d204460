#!/usr/bin/env python3
"""Every pointer into docs/design.md names a section that exists.

Code, scripts and docs point at the design document as  design.md "Section"  (also
design.md, "Section"). A section is a heading (#, ##, ...) or a paragraph's bold run-in title
(**Title.** or - **Title.**). A pointer to a section that was renamed or never written fails,
naming the file and line.
    check_doc_references.py SOURCE_DIR            check the tree
    check_doc_references.py --self-test           the check on a made-up tree must fail and pass
"""
import re
import sys
import tempfile
from pathlib import Path

POINTER = re.compile(r'design\.md,? "([^"]+)"')
HEADING = re.compile(r"^#+\s+(.+?)\s*$")
RUN_IN = re.compile(r"^(?:- )?\*\*([^*]+?)\.?\*\*")
SUFFIXES = {".cpp", ".hpp", ".h", ".sh", ".py", ".yaml", ".md", ".txt", ".cmake", ".in", ".awk", ".1", ".5", ".8"}


def sections(design: Path) -> set:
    found = set()
    for line in design.read_text().splitlines():
        for pattern in (HEADING, RUN_IN):
            m = pattern.match(line)
            if m:
                found.add(m.group(1).rstrip("."))
    return found


def check(root: Path) -> list:
    known = sections(root / "docs" / "design.md")
    problems = []
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root)
        if not path.is_file() or path.suffix not in SUFFIXES or rel.parts[0] in {"build", ".git"}:
            continue
        if path.resolve() == Path(__file__).resolve():  # its own examples
            continue
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            for name in POINTER.findall(line):
                # "Section" or "Section: sub" or a heading's prefix ("Units" for "Units and ...")
                if not any(s == name or s.startswith(name) for s in known):
                    problems.append(f"{rel}:{number}: design.md \"{name}\": no such section")
    return problems


def self_test() -> int:
    with tempfile.TemporaryDirectory() as d:
        root = Path(d)
        (root / "docs").mkdir()
        (root / "docs" / "design.md").write_text("# Design\n## Stalls\n**Held samples.** text\n")
        (root / "a.cpp").write_text('// see docs/design.md "Stalls" and design.md "Held samples"\n')
        if check(root):
            print("self-test: good pointers were refused")
            return 1
        (root / "b.cpp").write_text('// see docs/design.md "Safety"\n')
        if len(check(root)) != 1:
            print("self-test: a pointer to a missing section passed")
            return 1
    print("self-test: a missing section fails, existing ones pass")
    return 0


def main() -> int:
    if sys.argv[1:] == ["--self-test"]:
        return self_test()
    root = Path(sys.argv[1])
    problems = check(root)
    for p in problems:
        print(p)
    print(f"doc references: {len(problems)} pointers to missing sections of docs/design.md")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
