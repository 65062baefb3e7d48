"""Line numbers of the keys in a study file, so that an error can name the line.

``tomllib`` gives none, so TOML files are scanned line by line: table headers, keys
(dotted or quoted) and the keys of one-line inline tables. YAML files get theirs from
PyYAML's node marks. Both map a key path (a tuple of names) to a 1-based line.
"""

from __future__ import annotations

import re

_HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"""^\s*((?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*')(?:\s*\.\s*(?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*'))*)\s*=""")
_INLINE_KEY = re.compile(r"""[{,]\s*([A-Za-z0-9_\-]+|"[^"]*"|'[^']*')\s*=""")


def _parts(dotted: str) -> tuple:
    return tuple(p.strip().strip("\"'") for p in re.findall(r"""[A-Za-z0-9_\-]+|"[^"]*"|'[^']*'""", dotted))


def toml_lines(text: str) -> dict:
    lines: dict = {}
    table: tuple = ()
    for no, line in enumerate(text.splitlines(), start=1):
        h = _HEADER.match(line)
        if h:
            table = _parts(h.group(1))
            lines.setdefault(table, no)
            continue
        k = _KEY.match(line)
        if not k:
            continue
        path = table + _parts(k.group(1))
        for i in range(len(table) + 1, len(path) + 1):  # a dotted key defines its parents too
            lines.setdefault(path[:i], no)
        rest = line[k.end() :]
        if rest.lstrip().startswith("{"):
            for sub in _INLINE_KEY.finditer(rest):
                lines.setdefault(path + _parts(sub.group(1)), no)
    return lines


def yaml_lines(text: str) -> dict:
    import yaml

    lines: dict = {}

    def walk(node, path):
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                p = path + (str(key.value),)
                lines.setdefault(p, key.start_mark.line + 1)
                walk(value, p)

    try:
        walk(yaml.compose(text, Loader=yaml.SafeLoader), ())
    except yaml.YAMLError:
        pass  # the parser reports it
    return lines


def line_of(lines: dict, path: tuple) -> int | None:
    """The line of ``path``, or of its nearest parent that has one."""
    path = tuple(path)
    while path:
        if path in lines:
            return lines[path]
        path = path[:-1]
    return None
