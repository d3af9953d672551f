"""mkdocs hooks: the site's home page is README.md and its changelog page CHANGELOG.md.

Both files live at the repository root, where GitHub and PyPI show them; the site gets them
as generated pages (``index.md``, ``changelog.md``), so no copy is kept in docs/. Links in
the README that point into docs/ (``docs/domain.md``, ``docs/images/...``) are rewritten to
the site's pages; a relative link to any other file of the repository is refused, since the
site cannot serve it.
"""

from __future__ import annotations

import re
from pathlib import Path

from mkdocs.structure.files import File

PAGES = {"index.md": "README.md", "changelog.md": "CHANGELOG.md"}
"""Generated page -> the root file it shows."""
LINK = re.compile(r"(!?\[[^\]]*\]\()([^)\s]+)(\))")


def _site_link(target: str, source: str) -> str:
    if re.match(r"^[a-z][a-z0-9+.-]*:|^#", target):
        return target  # an address or an anchor on the page
    if target.startswith("docs/"):
        return target[len("docs/") :]
    for page, root_file in PAGES.items():
        if target == root_file or target.startswith(root_file + "#"):
            return page + target[len(root_file) :]
    raise ValueError(
        f"{source} links to {target!r}, a file the documentation site does not serve; "
        f"link into docs/ or to a web address"
    )


def page_text(root: Path, root_file: str) -> str:
    """The Markdown of ``root_file`` with its links rewritten for the site."""
    text = (root / root_file).read_text(encoding="utf-8")
    return LINK.sub(lambda m: m[1] + _site_link(m[2], root_file) + m[3], text)


def on_files(files, config):
    root = Path(config.config_file_path).parent
    for page, root_file in PAGES.items():
        if files.get_file_from_path(page) is not None:
            raise ValueError(f"docs/{page} must not exist: the site makes it from {root_file}")
        files.append(File.generated(config, page, content=page_text(root, root_file)))
    return files
