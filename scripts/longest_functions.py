#!/usr/bin/env python3
"""Print the longest functions in src/ (default ten): lines from `def` to the function's last
line, docstring and comments included.

    scripts/longest_functions.py [--top 10] [--root src]
"""

from __future__ import annotations

import argparse
import ast
from pathlib import Path


def functions(root: Path):
    """(lines, "path:line qualified.name") of every function and method under root."""
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        stack = [(tree, "")]
        while stack:
            node, prefix = stack.pop()
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    name = f"{prefix}{child.name}"
                    if not isinstance(child, ast.ClassDef):
                        start = min([child.lineno] + [d.lineno for d in child.decorator_list])
                        yield child.end_lineno - start + 1, f"{path}:{child.lineno} {name}"
                    stack.append((child, name + "."))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--top", type=int, default=10)
    ap.add_argument("--root", default="src")
    args = ap.parse_args()
    for n, where in sorted(functions(Path(args.root)), key=lambda t: -t[0])[:args.top]:
        print(f"{n:4d}  {where}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
