"""MkDocs hook (mkdocs.yml ``hooks:``): a missing docstring on a page of the API reference fails
``mkdocs build --strict``.

mkdocstrings renders an object without a docstring as nothing (``show_if_no_docstring: false``)
and says nothing, so a public function added without one would silently vanish from the API page.
For every ``::: identifier`` on a page this hook loads the identifier statically with griffe (what
mkdocstrings itself reads), walks what mkdocstrings renders of it (a module's ``__all__``, or its
own public definitions when it has none; a class's public methods and nested classes) and logs a
warning for each object whose docstring is missing or empty; ``--strict`` turns warnings into a
failed build. Attributes (dataclass fields, enum members) are not required to have one.
Runs offline: griffe reads the source tree, nothing is imported or fetched.
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

import griffe

log = logging.getLogger("mkdocs.hooks.api_docstrings")
IDENTIFIER = re.compile(r"^:::[ \t]*([\w.]+)", re.MULTILINE)


def _load(identifier: str, root: Path, cache: dict):
    top = identifier.split(".")[0]
    if top not in cache:
        cache[top] = griffe.load(top, search_paths=[str(root)], resolve_aliases=True,
                                 resolve_external=False)
    obj = cache[top]
    for part in identifier.split(".")[1:]:
        obj = obj.members[part]
    return obj


def _rendered_members(obj):
    """The members mkdocstrings renders below ``obj`` (with mkdocs.yml's ``filters: ["!^_"]``)."""
    if obj.is_module:
        exports = obj.exports
        if exports is not None:
            names = [n if isinstance(n, str) else n.name for n in exports]
            return [obj.members[n] for n in names if n in obj.members]
        return [m for n, m in obj.members.items() if not n.startswith("_") and not m.is_alias
                and not m.is_module]
    if obj.is_class:
        return [m for n, m in obj.members.items() if not n.startswith("_") and not m.is_alias]
    return []


def undocumented(obj, seen: set | None = None) -> list[str]:
    """Paths of the objects rendered from ``obj`` (itself included) that have no docstring."""
    seen = set() if seen is None else seen
    target = obj.final_target if obj.is_alias else obj
    if target.path in seen or target.is_attribute:
        return []
    seen.add(target.path)
    missing = [] if target.docstring and target.docstring.value.strip() else [obj.path]
    for member in _rendered_members(target):
        try:
            missing += undocumented(member, seen)
        except griffe.AliasResolutionError:
            missing.append(f"{member.path} (an import that does not resolve)")
    return missing


def on_page_markdown(markdown, page, config, files, **kwargs):
    identifiers = IDENTIFIER.findall(markdown)
    if not identifiers:
        return markdown
    root = Path(config.config_file_path).parent
    cache: dict = {}
    for identifier in identifiers:
        for path in undocumented(_load(identifier, root, cache)):
            log.warning(f"{page.file.src_path}: `{path}` (under `::: {identifier}`) has no "
                        "docstring, so the API reference would leave it out silently")
    return markdown


class CommentDocstrings(griffe.Extension):
    """A griffe extension (mkdocs.yml, the python handler's ``extensions``): the ``#:`` comments
    this code documents its fields and constants with (Sphinx's convention, on the line or on the
    lines just above) become the attributes' docstrings, so the API page lists the fields of
    ``Plan``, ``Problem`` and the planners' options with their units instead of bare names."""

    def on_attribute_instance(self, *, attr, **kwargs):
        if attr.docstring is not None or attr.lineno is None:
            return
        try:
            lines = attr.module.lines
        except Exception:       # no source (a compiled module): nothing to read
            return
        i = attr.lineno - 1
        trailing = re.search(r"#:\s?(.*)$", lines[i]) if i < len(lines) else None
        text = [trailing.group(1)] if trailing else []
        j = i - 1
        while not text and j >= 0 and lines[j].strip().startswith("#:"):
            j -= 1
        if not text:
            text = [line.strip()[2:].strip() for line in lines[j + 1:i]]
        if any(t.strip() for t in text):
            attr.docstring = griffe.Docstring("\n".join(text).strip(), lineno=attr.lineno, parent=attr)
