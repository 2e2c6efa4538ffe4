"""mkdocs hooks of the documentation site.

- Every object the API reference documents, and every public function, class and property of
  it that mkdocstrings would render, must have a docstring: mkdocstrings leaves an object
  without one out of the page silently, so each is reported as a warning, which
  `mkdocs build --strict` turns into a failure.
- The tutorial notebook links to the other pages as files (``model.md``), which is right in
  Jupyter; on the site such a link becomes the page's URL, and a link to no page is a warning.
"""

from __future__ import annotations

import logging
import posixpath
import re

import griffe
import yaml

log = logging.getLogger("mkdocs.hooks.docstrings")

_DIRECTIVE = re.compile(r"^::: (\S+)[ \t]*\n((?:[ \t]+\S.*\n?)*)", re.MULTILINE)
_packages: dict[str, griffe.Object] = {}


def _load(path: str) -> griffe.Object:
    root = path.split(".")[0]
    if root not in _packages:
        _packages[root] = griffe.load(root, search_paths=["python"], resolve_aliases=False)
    obj = _packages[root]
    return obj if path == root else obj[path[len(root) + 1 :]]


def _final(obj: griffe.Object | griffe.Alias) -> griffe.Object | None:
    try:
        return obj.final_target if obj.is_alias else obj
    except griffe.AliasResolutionError:
        return None


def _undocumented(obj: griffe.Object, members: list[str] | None) -> list[str]:
    missing = [] if obj.docstring and obj.docstring.value.strip() else [obj.path]
    if obj.is_class or obj.is_module:
        for name, member in obj.members.items():
            if name.startswith("_") or (members is not None and name not in members):
                continue
            if member.is_alias:
                continue
            documentable = member.is_function or member.is_class or "property" in member.labels
            if documentable and not (member.docstring and member.docstring.value.strip()):
                missing.append(f"{obj.path}.{name}")
    return missing


def on_page_markdown(markdown, page, config, files):
    for match in _DIRECTIVE.finditer(markdown):
        path, block = match.group(1), match.group(2)
        options = (yaml.safe_load(block) or {}).get("options", {}) if block.strip() else {}
        members = options.get("members")
        try:
            obj = _final(_load(path))
        except KeyError:
            obj = None
        if obj is None:
            log.warning("%s: `%s` is not an object of the package", page.file.src_path, path)
            continue
        for name in _undocumented(obj, members if isinstance(members, list) else None):
            log.warning("%s: `%s` has no docstring", page.file.src_path, name)
    return markdown


_MD_LINK = re.compile(r'href="([^":#?]+\.md)(#[^"]*)?"')


def on_page_content(html, page, config, files):
    if not page.file.src_uri.endswith(".ipynb"):
        return html

    def relink(match: re.Match[str]) -> str:
        target = posixpath.normpath(posixpath.join(posixpath.dirname(page.file.src_uri), match[1]))
        file = files.get_file_from_path(target)
        if file is None or not file.is_documentation_page():
            log.warning("%s: the link `%s` points to no page", page.file.src_path, match[1])
            return match[0]
        return f'href="{file.url_relative_to(page.file)}{match[2] or ""}"'

    return _MD_LINK.sub(relink, html)
