"""Line numbers of the keys in a study file, so that an error can name the line.

``tomllib`` gives none, so TOML files are scanned line by line: table headers, keys
(dotted or quoted) and the keys of one-line inline tables. YAML files get theirs from
PyYAML's node marks. Both map a key path (a tuple of names) to a 1-based line.
"""

from __future__ import annotations

import json
import re

_HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"""^\s*((?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*')(?:\s*\.\s*(?:[A-Za-z0-9_\-]+|"[^"]*"|'[^']*'))*)\s*=""")
_INLINE_KEY = re.compile(r"""[{,]\s*([A-Za-z0-9_\-]+|"[^"]*"|'[^']*')\s*=""")


def _key(part: str) -> str:
    if part.startswith('"'):
        try:
            return json.loads(part)  # a basic string's escapes (\uXXXX, \", ...) are JSON's
        except ValueError:
            return part.strip('"')
    return part.strip("'")


def _parts(dotted: str) -> tuple:
    return tuple(_key(p.strip()) for p in re.findall(r"""[A-Za-z0-9_\-]+|"(?:[^"\\]|\\.)*"|'[^']*'""", dotted))


_MULTILINE = re.compile(r'"""|\'\'\'')


def toml_lines(text: str) -> dict:
    lines: dict = {}
    table: tuple = ()
    inside = None  # the delimiter of the multi-line string we are in, if any
    for no, line in enumerate(text.split("\n"), start=1):  # TOML's lines end at \n only
        starts_inside = inside
        for m in _MULTILINE.finditer(line):
            if inside is None:
                inside = m.group(0)
            elif m.group(0) == inside:
                inside = None
        if starts_inside is not None:
            continue  # text inside a multi-line string holds no keys
        h = _HEADER.match(line)
        if h:
            table = _parts(h.group(1))
            for i in range(1, len(table) + 1):  # [a.b.c] defines a, a.b too
                lines.setdefault(table[:i], no)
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

    seen: set = set()

    def walk(node, path):
        if isinstance(node, yaml.MappingNode) and id(node) not in seen:
            seen.add(id(node))  # an alias can point back up the tree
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
