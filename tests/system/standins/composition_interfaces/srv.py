"""The service names ``launch_ros`` refers to (LoadNode, UnloadNode, ListNodes): any use raises."""


class StandInUsed(RuntimeError):
    """A stand-in service type was used: composable nodes need the real composition_interfaces."""


def _refuse(what: str):
    raise StandInUsed(f"composition_interfaces stand-in (tests only): {what} is not available; "
                      "composable nodes need the real composition_interfaces package")


class _RefusingType(type):
    """Attributes other than Request/Response (rclpy reads _TYPE_SUPPORT etc.) raise."""

    def __getattr__(cls, name):
        _refuse(f"{cls.__name__}.{name}")


class _Message(metaclass=_RefusingType):
    def __init__(self, *args, **kwargs):
        _refuse(f"creating a {type(self).__qualname__}")


def _service(name: str) -> type:
    request = _RefusingType(f"{name}.Request", (_Message,), {"__qualname__": f"{name}.Request"})
    response = _RefusingType(f"{name}.Response", (_Message,), {"__qualname__": f"{name}.Response"})
    return _RefusingType(name, (), {"Request": request, "Response": response})


LoadNode = _service("LoadNode")
UnloadNode = _service("UnloadNode")
ListNodes = _service("ListNodes")
