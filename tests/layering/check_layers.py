#!/usr/bin/env python3
"""The layering of the top-level parts (docs/design.md "Layers"), checked on the include graph.

Each part may include its own headers and those of the parts below it, nothing above: control and
drivers know nothing of each other or of anything else, config reads into their types, the
simulator (vcan-sim) builds on config, and the daemon wires them all. With that order the graph
between the parts has no cycle. Every #include "teleop/..." of every source and header of a part
is checked; a violation names the file, the line and the part it reached.

Within daemon, the cycle (the sources of the teleop_cycle target in daemon/CMakeLists.txt) and every
daemon header they include, directly or through other daemon headers, reach only CYCLE_ALLOWED:
the cycle takes its own parameters, never a configuration or the simulator.
    check_layers.py SOURCE_DIR
"""
import re
import sys
from pathlib import Path

# part (folder) -> the include roots (teleop/<root>/ or teleop/<root>.hpp) it may use. teleop::error
# (teleop/error.hpp and teleop/json.hpp: header-only, std-only) is below every part.
BASE = {"error", "json"}
ALLOWED = {
    "control": {"control"} | BASE,
    "drivers": {"drivers"} | BASE,
    "config": {"config", "control", "drivers"} | BASE,
    "vcan-sim": {"sim", "config", "control", "drivers"} | BASE,
    "daemon": {"daemon", "sim", "config", "control", "drivers"} | BASE,
}
OWN = {"control": "control", "drivers": "drivers", "config": "config", "vcan-sim": "sim", "daemon": "daemon"}
INCLUDE = re.compile(r'^\s*#\s*include\s+"teleop/([a-z_]+)[/.]')
CYCLE_ALLOWED = {"daemon", "control", "drivers", "error"}
DAEMON_HEADER = re.compile(r'^\s*#\s*include\s+"(teleop/daemon/[A-Za-z0-9_/]+\.hpp)"')


def cycle_sources(root: Path) -> list:
    """The sources of add_library(teleop_cycle ...) in daemon/CMakeLists.txt."""
    text = (root / "daemon" / "CMakeLists.txt").read_text()
    m = re.search(r"add_library\(teleop_cycle\s+([^)]*)\)", text)
    if not m:
        return []
    return [root / "daemon" / w for w in m.group(1).split() if w.endswith(".cpp")]


def check_cycle(root: Path, problems: list) -> int:
    """The cycle's include closure within daemon reaches nothing outside CYCLE_ALLOWED."""
    sources = cycle_sources(root)
    if not sources:
        problems.append("daemon/CMakeLists.txt: no add_library(teleop_cycle ...) found")
        return 0
    seen, todo = set(), list(sources)
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        if not path.exists():
            problems.append(f"{path.relative_to(root)}: listed or included by the cycle, not found")
            continue
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            m = INCLUDE.match(line)
            if m and m.group(1) not in CYCLE_ALLOWED:
                problems.append(f"{path.relative_to(root)}:{number}: the cycle (teleop_cycle) includes "
                                f"teleop/{m.group(1)}/ (allowed: {', '.join(sorted(CYCLE_ALLOWED))})")
            h = DAEMON_HEADER.match(line)
            if h:
                todo.append(root / "daemon" / "include" / h.group(1))
    return len(seen)


def main() -> int:
    root = Path(sys.argv[1])
    problems, files = [], 0
    for part, allowed in ALLOWED.items():
        for path in sorted((root / part).rglob("*")):
            if path.suffix not in {".hpp", ".cpp", ".h", ".in"} or "build" in path.parts:
                continue
            files += 1
            for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
                m = INCLUDE.match(line)
                if m and m.group(1) not in allowed:
                    problems.append(f"{path.relative_to(root)}:{number}: {part} includes teleop/{m.group(1)}/ "
                                    f"(allowed: {', '.join(sorted(allowed))})")
    # The order above is a layering only if no part may include one that may include it back.
    owner = {v: k for k, v in OWN.items()}
    for part, allowed in ALLOWED.items():
        for other in allowed - {OWN[part]} - BASE:
            if OWN[part] in ALLOWED[owner[other]]:
                problems.append(f"the rules let {part} and {owner[other]} include each other")
    cycle_files = check_cycle(root, problems)
    for p in problems:
        print(p)
    print(f"layering: {files} files of {len(ALLOWED)} parts, the cycle's {cycle_files} files, "
          f"{len(problems)} violations")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
