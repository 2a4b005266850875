"""Rewrite the generated parts of docs/problem-files.md from the problem schema.

The page's TOML reference (every key with the default problem's value and its help) and its key
tables (kind, allowed values, default, flag) are written from the declarations of the keys
(bat_opt.schema.key on each table's dataclass), between the page's ``<!-- generated: NAME -->``
and ``<!-- end generated: NAME -->`` markers; tests/test_readme.py fails when the page and the
schema differ. Run it after changing a key:

    python tools/write_reference.py
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "problem-files.md"


def generated() -> dict[str, str]:
    """NAME -> the text between the page's NAME markers."""
    from bat_opt.problem import reference_markdown, reference_toml

    return {"reference_toml": "```toml\n" + reference_toml() + "```\n", "reference_markdown": reference_markdown()}


def region(name: str) -> re.Pattern:
    """The page's region NAME: its markers and what lies between them (group 1)."""
    return re.compile(rf"(?<=<!-- generated: {name} -->\n)(.*?)(?=<!-- end generated: {name} -->)", re.S)


def rewrite(text: str) -> str:
    """``text`` with every generated region replaced by what the schema writes now."""
    for name, body in generated().items():
        pattern = region(name)
        if not pattern.search(text):
            raise SystemExit(f"{PAGE}: no <!-- generated: {name} --> ... <!-- end generated: {name} --> markers")
        text = pattern.sub(lambda m: body, text)
    return text


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    new = rewrite(PAGE.read_text())
    PAGE.write_text(new)
    print(f"wrote {PAGE.relative_to(ROOT)}")
