"""Message classes from type names (``pkg/msg/Type``) and CDR (de)serialisation of bags' data."""

from __future__ import annotations

import importlib
from functools import lru_cache

from .errors import BagError


@lru_cache(maxsize=None)
def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type`` (raises BagError when it is not installed)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise BagError(f"message type '{type_name}' is not of the form pkg/msg/Type")
    package, namespace, name = parts
    try:
        module = importlib.import_module(f"{package}.{namespace}")
        return getattr(module, name)
    except (ImportError, AttributeError) as err:
        raise BagError(f"message type '{type_name}' is not installed ({err})") from err


def deserialize(data: bytes, type_name: str):
    """A CDR buffer as a message object of ``type_name``."""
    from rclpy.serialization import deserialize_message

    try:
        return deserialize_message(data, message_class(type_name))
    except BagError:
        raise
    except Exception as err:  # noqa: BLE001 - rclpy raises plain exceptions on bad CDR
        raise BagError(f"cannot deserialize a {type_name} message ({err})") from err
