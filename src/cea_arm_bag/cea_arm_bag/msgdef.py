"""A message type's full definition text, concatenated the way rosbag2's MCAP plugin does it.

rosbag2 (rosbag2_storage_mcap, message_definition_cache) stores, as the schema data of a type,
the type's own ``.msg`` file text, then for every dependency not yet written (depth first,
the dependencies of one file in sorted order) a newline, a line of 80 ``=``, a line
``MSG: pkg/Type`` (the name as written in the field, package added when missing) and that
file's text. Types without a ``.msg`` file fall back to ``.idl`` files (``IDL: `` lines, and
the root also gets a delimiter). Dependencies are found with rosbag2's field-type pattern.
"""

from __future__ import annotations

import re
import sys
from functools import lru_cache
from pathlib import Path

from .errors import BagError

DELIMITER = "=" * 80 + "\n"
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string",
})
_TYPE_NAME = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/((?:msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$")
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_INCLUDE = re.compile(r"(?:^|\n)#include\s+(?:\"|<)([a-zA-Z0-9_/]+)\.idl(?:\"|>)")
MAX_DEPTH = 50


def package_share_directory(package: str) -> Path:
    """``share/<package>`` from the ament index, else ``sys.prefix/share/<package>``."""
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(package))
    except Exception:  # noqa: BLE001 - not indexed: try the interpreter's prefix
        path = Path(sys.prefix) / "share" / package
        if path.is_dir():
            return path
        raise BagError(f"message package '{package}' not found in the ament index or {path.parent}") from None


def _split_type_name(type_name: str) -> tuple[str, str, str]:
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise BagError(f"message type name '{type_name}' is not of the form pkg/msg/Type")
    return match.group(1), (match.group(2) or "msg/").rstrip("/"), match.group(3)


@lru_cache(maxsize=None)
def definition_file_text(type_name: str, extension: str = ".msg") -> str:
    """The text of ``share/<pkg>/<msg|srv>/<Type><extension>`` (as stored, unmodified)."""
    package, namespace, name = _split_type_name(type_name)
    path = package_share_directory(package) / namespace / f"{name}{extension}"
    if not path.is_file():
        raise FileNotFoundError(str(path))
    return path.read_text()


def dependencies(text: str, package: str, fmt: str = "msg") -> list[str]:
    """Sorted, unique non-primitive type names used by one definition (rosbag2's rule)."""
    if fmt == "idl":
        return sorted(set(_IDL_INCLUDE.findall(text)))
    found = set()
    for field_type in _MSG_FIELD_TYPE.findall(text):
        if field_type in PRIMITIVE_TYPES:
            continue
        found.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(found)


def _concatenate(root: str, fmt: str) -> str:
    extension = "." + fmt
    label = "MSG: " if fmt == "msg" else "IDL: "
    seen: set[str] = set()

    def append(type_name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f"definition of {root}: dependencies nest deeper than {MAX_DEPTH}")
        text = definition_file_text(type_name, extension)
        result = text
        for dep in dependencies(text, _split_type_name(type_name)[0], fmt):
            if dep not in seen:
                seen.add(dep)
                result += "\n" + DELIMITER + label + dep + "\n" + append(dep, depth - 1)
        return result

    body = append(root, MAX_DEPTH)
    return body if fmt == "msg" else DELIMITER + label + root + "\n" + body


@lru_cache(maxsize=None)
def full_message_definition(type_name: str) -> tuple[str, str]:
    """``(schema_encoding, text)`` for a type such as ``sensor_msgs/msg/JointState``.

    Encoding ``ros2msg`` from ``.msg`` files, ``ros2idl`` when a ``.msg`` file is missing.
    """
    try:
        return "ros2msg", _concatenate(type_name, "msg")
    except FileNotFoundError:
        try:
            return "ros2idl", _concatenate(type_name, "idl")
        except FileNotFoundError as err:
            raise BagError(f"no .msg or .idl definition found for {type_name} ({err})") from err
