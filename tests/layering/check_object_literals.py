#!/usr/bin/env python3
"""One owner per CANopen object (issue 24): no raw object index outside objects.hpp.

An object index of CiA 301 (0x1000-0x1FFF) or CiA 402 (0x6000-0x6FFF) written as a four-hex-digit
literal in code (comments and string literals are not code) of drivers/, config/, vcan-sim/ or
daemon/ is a finding, except in the owner, drivers/include/teleop/drivers/canopen/objects.hpp.
Values that are no object index but look like one are named there too (an EMCY or abort code
stays in the codec's tables, between the lines "// canopen-codes: begin" and "// canopen-codes: end",
which this check skips). A finding names the file, the line and the literal.
    check_object_literals.py SOURCE_DIR        the self-test, then the tree
    check_object_literals.py --file FILE...    check these files only (the positive control)
    check_object_literals.py --self-test       a file with a literal must fail, one without pass
"""
import re
import sys
import tempfile
from pathlib import Path

PARTS = ("drivers", "config", "vcan-sim", "daemon")
OWNER = Path("drivers/include/teleop/drivers/canopen/objects.hpp")
LITERAL = re.compile(r"(?<![0-9A-Za-z_'])0[xX]([16][0-9A-Fa-f]{3})(?![0-9A-Za-z_'])")


def code_only(text: str) -> str:
    """The text with comments, string and character literals blanked (newlines kept)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif c == '"' or (c == "'" and not (i > 0 and text[i - 1].isalnum())):
            # a digit separator (1'000) is no character literal: it follows a digit
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            out.append(" " * (min(j + 1, n) - i))
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def findings(path: Path, shown: str) -> list:
    result = []
    text = path.read_text(errors="replace")
    skipped, inside = set(), False
    for number, line in enumerate(text.splitlines(), 1):
        if "// canopen-codes: begin" in line:
            inside = True
        elif "// canopen-codes: end" in line:
            inside = False
        elif inside:
            skipped.add(number)
    for number, line in enumerate(code_only(text).splitlines(), 1):
        if number in skipped:
            continue
        for m in LITERAL.finditer(line):
            result.append(f"{shown}:{number}: raw CANopen object literal {m.group(0)} "
                          f"(name it in {OWNER} and use the name)")
    return result


def check_tree(root: Path) -> list:
    problems, files = [], 0
    for part in PARTS:
        for path in sorted((root / part).rglob("*")):
            if path.suffix not in {".hpp", ".cpp", ".h"} or "build" in path.parts:
                continue
            rel = path.relative_to(root)
            if rel == OWNER:
                continue
            files += 1
            problems += findings(path, str(rel))
    print(f"object literals: {files} files of {', '.join(PARTS)}")
    return problems


def self_test() -> int:
    with tempfile.TemporaryDirectory() as d:
        bad = Path(d) / "bad.cpp"
        bad.write_text('constexpr std::uint16_t kStatusword = 0x6041;  // "0x6041" in a comment\n')
        good = Path(d) / "good.cpp"
        good.write_text('// 0x6041 only in a comment\nconst char* s = "0x1018"; int n = 1\'000; int m = 0x60410;\n'
                        '// canopen-codes: begin\ncase 0x6100: return "internal software error";\n'
                        '// canopen-codes: end\n')
        bad_found, good_found = findings(bad, "bad.cpp"), findings(good, "good.cpp")
    ok = len(bad_found) == 1 and not good_found
    print(f"self-test: a literal found {len(bad_found)} time(s) (1 expected), "
          f"comments and strings {len(good_found)} (0 expected): {'ok' if ok else 'BROKEN'}")
    return 0 if ok else 1


def main() -> int:
    if sys.argv[1:2] == ["--self-test"]:
        return self_test()
    if sys.argv[1:2] == ["--file"]:
        problems = [p for f in sys.argv[2:] for p in findings(Path(f), f)]
    else:
        # The positive control first: a check that cannot fail proves nothing.
        if self_test() != 0:
            return 1
        problems = check_tree(Path(sys.argv[1]))
    for p in problems:
        print(p)
    print(f"{len(problems)} raw object literals")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
