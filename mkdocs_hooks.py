"""MkDocs hook: the docstrings' Sphinx roles as cross-references.

SlipRun's docstrings name other objects with Sphinx roles (``:func:`slip_env.simulate```,
``:class:`~slip_env.env.core.EnvSettings```). mkdocstrings renders them as the role's name
followed by the code, so this hook turns each one into an optional autorefs cross-reference: a
link when the object is on one of the API pages, plain code otherwise (no warning either way).
A leading ``~`` shows only the last component, as in Sphinx.
"""

from __future__ import annotations

import re
from typing import Any

ROLE_RE = re.compile(r":(?:py:)?(?:mod|func|class|data|attr|meth|obj|exc|const):<code>(~?)([^<]*)</code>")


def _autoref(match: re.Match[str]) -> str:
    tilde, target = match.group(1), match.group(2)
    shown = target.rsplit(".", 1)[-1] if tilde else target
    identifier = target.lstrip(".").removesuffix("()")
    return f'<autoref identifier="{identifier}" optional><code>{shown}</code></autoref>'


def on_page_content(html: str, **kwargs: Any) -> str:
    return ROLE_RE.sub(_autoref, html)
