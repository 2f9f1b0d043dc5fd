"""Griffe extension of the API pages: a module or class attribute shows its value only when it is a literal.

``TEST_VELOCITY = 0.05`` says something; ``SECTIONS = {"damper": {"stroke_m": _n("m", 1e-3, 2), ...}}`` rendered
on one line says nothing and shows private helper names (the design-file keys have their own page, generated from
those tables). The attribute's docstring stays.
"""

from __future__ import annotations

import ast

import griffe


def _literal(node) -> bool:
    try:
        ast.literal_eval(node)
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        return False
    return True


class LiteralValuesOnly(griffe.Extension):
    """Drop the rendered value of an attribute assigned anything but a Python literal."""

    def on_attribute_instance(self, *, node, attr, agent, **kwargs) -> None:
        value = getattr(node, "value", None)
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and value is not None and not _literal(value):
            attr.value = None
