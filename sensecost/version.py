"""The kernel version: a hash of the code that can change a run's numbers.

It is part of every cache key, so a change to the kernels, the dynamics or the seeding
recomputes the runs it can affect, and nobody bumps a number by hand. Config models are
not in it: a run's key holds its whole resolved config (every default and normalised
field as a value), so a changed default or normalisation re-keys exactly the runs it
changes.
The hash is over the syntax trees of ``RESULT_SOURCES`` with docstrings, comments,
formatting and ``description=`` texts removed: rewording a docstring changes nothing.
"""

from __future__ import annotations

import ast
import hashlib
from functools import lru_cache
from pathlib import Path

#: Modules (relative to the package) whose code decides what a run computes.
RESULT_SOURCES = (
    "agents/kernels.py",
    "agents/params.py",
    "agents/run.py",
    "envs/actions.py",
    "envs/catalog.py",
    "envs/maps.py",
    "envs/mdp.py",
    "envs/random_maps.py",
    "envs/spec.py",
    "runner/compute.py",
    "seeding.py",
)


class _Strip(ast.NodeTransformer):
    """Drop docstrings and ``description=...`` keyword arguments."""

    def _body(self, node):
        self.generic_visit(node)
        body = node.body
        first = body[0] if body else None
        value = first.value if isinstance(first, ast.Expr) else None
        if isinstance(value, ast.Constant) and isinstance(value.value, str):
            node.body = body[1:] or [ast.Pass()]
        return node

    visit_Module = visit_FunctionDef = visit_ClassDef = visit_AsyncFunctionDef = _body

    def visit_Call(self, node):
        self.generic_visit(node)
        node.keywords = [k for k in node.keywords if k.arg != "description"]
        return node


def source_digest(text: str) -> str:
    """sha256 hex of a module's syntax tree without docstrings and descriptions."""
    tree = _Strip().visit(ast.parse(text))
    return hashlib.sha256(ast.dump(tree, annotate_fields=False).encode()).hexdigest()


@lru_cache(maxsize=1)
def kernel_version() -> str:
    """12 hex digits identifying the result-deciding code of this installation."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for rel in RESULT_SOURCES:
        digest.update(rel.encode())
        digest.update(source_digest((root / rel).read_text()).encode())
    return digest.hexdigest()[:12]
