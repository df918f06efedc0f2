#!/usr/bin/env python3
"""Print the import graph between GestureLab's top-level packages (and core_model's
subpackages), read from the source with `ast`: `python scripts/import_graph.py [--mermaid]
[ROOT]`.

Each edge is "a -> b (n)": n modules of package a import something from package b. Imports
inside functions count too (they are still dependencies); `TYPE_CHECKING` blocks do not.
"""

from __future__ import annotations

import argparse
import ast
from collections import Counter
from pathlib import Path

PACKAGES = ("annotator", "studies", "runs", "common", "demo", "config", "core_model")
SKIP = {".venv", "node_modules", "tests", "bench", "scripts", "migrations"}


def _node_of(module: str) -> str | None:
    """Return the graph node a dotted module belongs to, or None outside the project."""
    parts = module.split(".")
    if parts[0] not in PACKAGES:
        return None
    if parts[0] == "core_model" and len(parts) > 1 and parts[1] == "runs":
        return "core_model.runs"  # the Django app that lived inside the numeric package
    return parts[0]


def _imported(tree: ast.AST, module: str) -> set[str]:
    """Return the dotted modules a parsed module imports, outside TYPE_CHECKING blocks."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            return
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.rsplit(".", node.level)[0]
                found.add(f"{base}.{node.module}" if node.module else base)
            elif node.module:
                found.add(node.module)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


def import_graph(root: Path) -> Counter[tuple[str, str]]:
    """Return how many modules of each package import each other package (plus django)."""
    edges: Counter[tuple[str, str]] = Counter()
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root)
        if SKIP & set(rel.parts) or rel.parts[0] not in PACKAGES:
            continue
        module = ".".join(rel.with_suffix("").parts).removesuffix(".__init__")
        source = _node_of(module)
        targets = set()
        for name in _imported(ast.parse(path.read_text(), str(path)), module):
            target = "django" if name.split(".")[0] == "django" else _node_of(name)
            if target and target != source:
                targets.add(target)
        for target in targets:
            edges[(source, target)] += 1
    return edges


def mermaid(edges: Counter[tuple[str, str]]) -> str:
    """Return the graph as a Mermaid flowchart, top to bottom, each edge labelled with its count."""
    nodes = sorted({node for edge in edges for node in edge})
    lines = ["flowchart TD"]
    lines += [f"    {node.replace('.', '_')}[{node}]" for node in nodes]
    lines += [
        f"    {source.replace('.', '_')} -->|{n}| {target.replace('.', '_')}"
        for (source, target), n in sorted(edges.items())
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "root", nargs="?", default=Path(__file__).resolve().parent.parent, type=Path
    )
    parser.add_argument("--mermaid", action="store_true", help="print a Mermaid flowchart")
    args = parser.parse_args()
    edges = import_graph(args.root)
    if args.mermaid:
        print(mermaid(edges))
    else:
        for (source, target), n in sorted(edges.items()):
            print(f"{source} -> {target} ({n})")


if __name__ == "__main__":
    main()
