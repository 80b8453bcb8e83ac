"""Structure metrics of the code base (issue 11's closing note): module sizes,
the longest functions, how many imports sit inside functions.

    python benchmarks/code_metrics.py [ROOT]

ROOT defaults to the repository this file is in; pass another checkout (for
example a `git worktree` of an older commit) to measure it the same way.
Counts cover the packages `quadgen/`, `tasks/` and `flows/`. A module's size is
its number of lines; a function's length is `end_lineno - lineno + 1` of its
`def` (nested functions count inside their parent and on their own).
"""

from __future__ import annotations

import ast
import statistics
import sys
from pathlib import Path

PACKAGES = ("quadgen", "tasks", "flows")


def _python_files(root: Path) -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (root / pkg).rglob("*.py"))


def _is_project(node: ast.Import | ast.ImportFrom) -> bool:
    if isinstance(node, ast.ImportFrom):
        return node.level > 0 or (node.module or "").split(".")[0] in PACKAGES
    return any(alias.name.split(".")[0] in PACKAGES for alias in node.names)


def _imports(tree: ast.AST) -> tuple[int, int, int, int]:
    """(import statements, those inside a function body, project-internal ones, internal inside a function)."""
    counts = [0, 0, 0, 0]

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import | ast.ImportFrom):
                internal = _is_project(child)
                counts[0] += 1
                counts[1] += in_function
                counts[2] += internal
                counts[3] += internal and in_function
            visit(child, in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef))

    visit(tree, False)
    return tuple(counts)


def measure(root: Path) -> dict:
    sizes: dict[str, int] = {}
    functions: list[tuple[int, str]] = []
    imports = [0, 0, 0, 0]
    for path in _python_files(root):
        rel = path.relative_to(root).as_posix()
        text = path.read_text()
        sizes[rel] = len(text.splitlines())
        tree = ast.parse(text, filename=rel)
        imports = [a + b for a, b in zip(imports, _imports(tree), strict=True)]
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                functions.append((node.end_lineno - node.lineno + 1, f"{rel}:{node.lineno} {node.name}"))
    largest = max(sizes, key=sizes.get)
    functions.sort(key=lambda item: (-item[0], item[1]))
    return {
        "files": len(sizes),
        "lines": sum(sizes.values()),
        "median_file_lines": statistics.median(sizes.values()),
        "largest_file": (largest, sizes[largest]),
        "longest_functions": functions[:10],
        "imports": imports[0],
        "function_local_imports": imports[1],
        "project_imports": imports[2],
        "project_function_local_imports": imports[3],
    }


def main(argv: list[str]) -> int:
    root = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parents[1]
    m = measure(root)
    print(f"root: {root}")
    print(f"python files: {m['files']}, lines: {m['lines']}")
    print(f"median file: {m['median_file_lines']} lines; largest: {m['largest_file'][0]} ({m['largest_file'][1]} lines)")
    print(f"import statements: {m['imports']}, inside functions: {m['function_local_imports']}")
    print(
        f"imports of quadgen/tasks/flows: {m['project_imports']}, inside functions: {m['project_function_local_imports']}"
    )
    print("ten longest functions (lines):")
    for length, where in m["longest_functions"]:
        print(f"  {length:4d}  {where}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
