"""Rewrite the generated parts of docs/problem-files.md and docs/truth.md from the schemas.

The problem file's TOML reference (every key with the default problem's value and its help), the
world file's (every key with its default), and their key tables (kind, allowed values, default,
flag) are written from the declarations of the keys (bat_opt.schema.key on each table's
dataclass), between a page's ``<!-- generated: NAME -->`` and ``<!-- end generated: NAME -->``
markers; tests/test_readme.py fails when a page and the schema differ. Run it after changing a
key:

    python tools/write_reference.py
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the pages with generated regions
PAGES = {"problem": ROOT / "docs" / "problem-files.md", "world": ROOT / "docs" / "truth.md"}
PAGE = PAGES["problem"]


def generated(page: str = "problem") -> dict[str, str]:
    """NAME -> the text between the NAME markers of ``page`` ("problem" or "world")."""
    if page == "world":
        from bat_opt.sim.worlds import world_reference_markdown, world_reference_toml

        return {"world_reference_toml": "```toml\n" + world_reference_toml() + "```\n",
                "world_reference_markdown": world_reference_markdown()}
    from bat_opt.problem import reference_markdown, reference_toml

    return {"reference_toml": "```toml\n" + reference_toml() + "```\n", "reference_markdown": reference_markdown()}


def region(name: str) -> re.Pattern:
    """The page's region NAME: its markers and what lies between them (group 1)."""
    return re.compile(rf"(?<=<!-- generated: {name} -->\n)(.*?)(?=<!-- end generated: {name} -->)", re.S)


def rewrite(text: str, page: str = "problem") -> str:
    """``text`` (the page ``page``) with every generated region replaced by what the schema writes now."""
    for name, body in generated(page).items():
        pattern = region(name)
        if not pattern.search(text):
            raise SystemExit(f"{PAGES[page]}: no <!-- generated: {name} --> ... <!-- end generated: {name} --> markers")
        text = pattern.sub(lambda m: body, text)
    return text


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    for page, path in PAGES.items():
        path.write_text(rewrite(path.read_text(), page))
        print(f"wrote {path.relative_to(ROOT)}")
