"""A griffe extension for the API reference: the docstrings' ``Example:`` sections as examples.

The project's docstrings head their doctests ``Example:`` (ruff's Google convention takes it);
griffe reads only ``Examples:`` as examples and renders ``Example:`` as an admonition of plain
text, whose ``>>>`` lines and ``x["a"]["b"]`` then read as Markdown. Nothing else changes.
"""

import re

import griffe

_EXAMPLE = re.compile(r"^(\s*)Example:$", re.MULTILINE)


class ExampleSections(griffe.Extension):
    """Rename each docstring's ``Example:`` section to ``Examples:`` before griffe parses it."""

    def on_instance(self, *, obj, **kwargs) -> None:
        """Rewrite ``obj``'s docstring (every module, class, function and attribute griffe loads)."""
        if obj.docstring is not None:
            obj.docstring.value = _EXAMPLE.sub(r"\1Examples:", obj.docstring.value)
