"""A small YAML emitter producing yaml-cpp's block style (what rosbag2's ``YAML::Dump`` writes).

Maps in insertion order, ``key: value``; nested maps and sequences indented by two spaces,
sequence items ``- ``; empty strings ``""``, None ``~``, empty sequence ``[]``, booleans
``true``/``false``; no trailing newline.
"""

from __future__ import annotations

import re

_PLAIN = re.compile(r"^[A-Za-z0-9_/][A-Za-z0-9_/.\-]*$")
_RESERVED = {"true", "false", "null", "yes", "no", "on", "off", "~", "y", "n"}


def _scalar(value) -> str:
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    text = str(value)
    if text and _PLAIN.match(text) and text.lower() not in _RESERVED and not _looks_numeric(text):
        return text
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _looks_numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _is_block(value) -> bool:
    return isinstance(value, (dict, list, tuple)) and len(value) > 0


def _lines(value, indent: int) -> list[str]:
    pad = " " * indent
    out: list[str] = []
    if isinstance(value, dict):
        for key, item in value.items():
            if _is_block(item):
                out.append(f"{pad}{key}:")
                out.extend(_lines(item, indent + 2))
            else:
                out.append(f"{pad}{key}: {_inline(item)}")
    else:
        for item in value:
            if _is_block(item):
                sub = _lines(item, indent + 2)
                out.append(f"{pad}- {sub[0][indent + 2:]}")
                out.extend(sub[1:])
            else:
                out.append(f"{pad}- {_inline(item)}")
    return out


def _inline(value) -> str:
    if isinstance(value, dict):
        return "~" if not value else "{}"
    if isinstance(value, (list, tuple)):
        return "[]"
    return _scalar(value)


def dump_yaml(value) -> str:
    """``value`` (dict / list / scalar) as yaml-cpp block-style text without trailing newline."""
    if not _is_block(value):
        return _inline(value)
    return "\n".join(_lines(value, 0))
