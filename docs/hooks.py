"""mkdocs hooks of the site: the design-file reference tables, generated from the code at build time.

``docs/design-file.md`` holds the prose; the marker ``<!-- design-file-keys -->`` is replaced by the tables of
``mrdesign.damper.reference.reference_markdown`` (every key, unit, default, range and meaning, read from the
objects that check the files), so the page cannot drift from what mrdesign accepts.
"""

from __future__ import annotations

import sys
from pathlib import Path

MARKER = "<!-- design-file-keys -->"
SRC = Path(__file__).resolve().parents[1] / "src"


def on_page_markdown(markdown, page, config, files):
    if MARKER not in markdown:
        return markdown
    if str(SRC) not in sys.path:  # the tree being documented, as mkdocstrings' `paths: [src]`
        sys.path.insert(0, str(SRC))
    from mrdesign.damper.reference import reference_markdown

    return markdown.replace(MARKER, reference_markdown(heading_level=3))
