"""Read a ROS 2 launch XML file (a documented subset) into the nodes it starts, without ``launch``.

``ros2 launch`` is not installable on the PyPI set-up of this repository, so the demo
starts its processes from ``stack.launch.xml`` through this module: one description of
the stack, read by ``ros2 launch`` on a Jazzy install and by ``load_launch`` here.

The subset, with the meaning ``launch``/``launch_ros`` give it (doc/launch.md):

* ``<launch>``: the root;
* ``<arg name= default= description=>`` with ``<choice value=/>`` children: a launch
  argument (no ``default``: required; with choices: the value must be one of them);
* ``<let name= value=/>``: set a launch configuration;
* ``<group>``: a scope; the ``let`` values and the namespace pushed inside end with it;
* ``<push-ros-namespace namespace=/>`` (or ``push_ros_namespace``): relative to the
  namespace in force, absolute if it starts with ``/``;
* ``<node pkg= exec= name= namespace= output=>`` with ``<param from=/>`` (a parameter
  file), ``<param name= value=/>`` and ``<remap from= to=/>``;
* ``if=``/``unless=`` on every action (``true``/``false``/``1``/``0``, any case);
* substitutions ``$(var NAME)``, ``$(find-pkg-share PKG)``, ``$(file-content PATH)``
  (the file's text, as Jazzy's ``FileContent``), ``$(equals A B)`` and ``$(not-equals A B)``
  (``true``/``false``), whose arguments may hold substitutions
  (``$(file-content $(find-pkg-share P)/urdf/a.urdf)``); no quoting inside them.

Anything else (a tag, an attribute, a substitution, text, an escape) is an error naming
it and its line, never ignored. So is a node whose package is not in the ament index
(``robot_state_publisher:=true`` on the PyPI set-up): ``ros2 launch`` fails there too
(``package '...' not found``). No rclpy here; ``ament_index_python`` resolves packages.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping
from xml.parsers import expat

#: The stack's launch file, in share/cea_arm_bringup/launch/.
STACK_LAUNCH_FILE = "stack.launch.xml"

_CONDITIONS = {"if", "unless"}
#: Tag -> attributes read; actions also take ``if``/``unless``.
_ACTIONS = {
    "arg": {"name", "default", "description"},
    "let": {"name", "value"},
    "group": set(),
    "push-ros-namespace": {"namespace"},
    "push_ros_namespace": {"namespace"},
    "node": {"pkg", "exec", "name", "namespace", "output"},
}
_CHILDREN = {"arg": {"choice": {"value"}}, "node": {"param": {"name", "value", "from"}, "remap": {"from", "to"}}}
#: Tag -> attributes it must have (a ``param`` needs ``from``, or ``name`` and ``value``).
_REQUIRED = {"arg": ("name",), "choice": ("value",), "let": ("name", "value"), "push-ros-namespace": ("namespace",),
             "push_ros_namespace": ("namespace",), "node": ("pkg", "exec"), "remap": ("from", "to")}
_OUTPUTS = {"screen", "log", "both"}
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_NAMESPACE = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]*)+\Z")


class LaunchFileError(ValueError):
    """The launch file is malformed, outside the subset, or its arguments are wrong."""


@dataclass(frozen=True)
class NodeLaunch:
    """One ``<node>``, resolved: what ``launch_ros`` would start.

    ``namespace``: absolute, '' for none; ``param_files``: paths, in file order;
    ``params``: (name, value) with the value as written (the node parses it as YAML);
    ``remaps``: (from, to); ``line``: of the ``<node>`` tag.
    """

    package: str
    executable: str
    name: str | None
    namespace: str
    param_files: tuple
    params: tuple
    remaps: tuple
    line: int

    def ros_arguments(self) -> list:
        """The node's ``--ros-args`` section, in launch_ros's order: name, namespace,
        parameter files, then the name/value parameters (launch_ros writes those to one
        more file after the others, so they win over them), then the remappings."""
        args = ["--ros-args"]
        if self.name is not None:
            args += ["-r", f"__node:={self.name}"]
        if self.namespace:
            args += ["-r", f"__ns:={self.namespace}"]
        for path in self.param_files:
            args += ["--params-file", path]
        for name, value in self.params:
            args += ["-p", f"{name}:={value}"]
        for source, target in self.remaps:
            args += ["-r", f"{source}:={target}"]
        return args


def package_installed(package: str) -> bool:
    """True if ``package`` is in the ament index (as ``ros2 run`` and ``ros2 launch`` look it up)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        get_package_prefix(package)
    except PackageNotFoundError:
        return False
    return True


def stack_launch_file() -> Path:
    """share/cea_arm_bringup/launch/stack.launch.xml of the installed package."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("cea_arm_bringup")) / "launch" / STACK_LAUNCH_FILE


def declared_arguments(path) -> dict:
    """{name: description or ''} of every ``<arg>`` in the file, as ``ros2 launch --show-args`` lists them."""
    path = Path(path)
    root, lines = _parse(path)
    _Reader(path, lines, package_installed).check(root)
    return {el.get("name"): el.get("description", "") for el in root.iter("arg")}


def load_launch(path, arguments: Mapping[str, str] | None = None, *,
                is_installed: Callable[[str], bool] = package_installed) -> list:
    """The nodes the launch file at ``path`` starts with ``arguments`` ({name: value}), in file order.

    Raises LaunchFileError for an argument the file does not declare, a required one not
    given, a value outside an argument's choices, a node whose package ``is_installed``
    says is absent (as ``ros2 launch`` fails on it), and anything outside the subset
    (naming the tag, attribute and line).
    """
    path = Path(path)
    root, lines = _parse(path)
    reader = _Reader(path, lines, is_installed)
    reader.check(root)
    arguments = {str(k): str(v) for k, v in (arguments or {}).items()}
    declared = {el.get("name") for el in root.iter("arg")}
    unknown = sorted(set(arguments) - declared)
    if unknown:
        raise LaunchFileError(f"{path}: unknown launch argument(s) {', '.join(unknown)}; "
                              f"the file declares: {', '.join(sorted(declared))}")
    nodes = []
    reader.actions(root, _Scope(dict(arguments), ""), nodes)
    return nodes


def _parse(path: Path):
    """(root element, {element: line}) of the XML file; checks the root and the tags' places."""
    builder = ET.TreeBuilder()
    lines = {}
    parser = expat.ParserCreate()

    def start(tag, attrs):
        lines[builder.start(tag, attrs)] = parser.CurrentLineNumber

    def text(data):
        if data.strip():
            raise LaunchFileError(f"{path}:{parser.CurrentLineNumber}: text {data.strip()!r} "
                                  "outside the launch XML subset (only tags and attributes)")

    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = text
    try:
        parser.Parse(path.read_bytes(), True)
    except expat.ExpatError as err:
        raise LaunchFileError(f"{path}: not well-formed XML: {err}") from err
    root = builder.close()
    if root.tag != "launch":
        raise LaunchFileError(f"{path}:{lines[root]}: the root tag is <{root.tag}>, not <launch>")
    if root.attrib:
        raise LaunchFileError(f"{path}:{lines[root]}: <launch> takes no attributes here, "
                              f"got {', '.join(sorted(root.attrib))}")
    return root, lines


@dataclass
class _Scope:
    """Launch configurations {name: value} and the namespace in force ('' or absolute)."""

    variables: dict
    namespace: str


class _Reader:
    """Walks the tree of one file; ``where(el)`` names the file and line in every error."""

    def __init__(self, path, lines, is_installed):
        self.path, self.lines, self.is_installed = path, lines, is_installed

    def where(self, el) -> str:
        return f"{self.path}:{self.lines[el]}"

    def error(self, el, text: str) -> LaunchFileError:
        return LaunchFileError(f"{self.where(el)}: <{el.tag}>: {text}")

    def check_attributes(self, el, allowed: set) -> None:
        extra = sorted(set(el.attrib) - allowed)
        if extra:
            raise self.error(el, f"unsupported attribute(s) {', '.join(extra)} (this subset reads: "
                                 f"{', '.join(sorted(allowed)) or 'none'})")

    def required(self, el, attr: str) -> str:
        if attr not in el.attrib:
            raise self.error(el, f"attribute '{attr}' is required")
        return el.get(attr)

    def check(self, parent) -> None:
        """Every tag, attribute and child under ``parent`` is in the subset (whatever the conditions)."""
        for el in parent:
            if el.tag not in _ACTIONS:
                raise self.error(el, f"unsupported tag in <{parent.tag}> (this subset reads: "
                                     f"{', '.join(sorted(_ACTIONS))})")
            self.check_attributes(el, _ACTIONS[el.tag] | _CONDITIONS)
            for attr in _REQUIRED.get(el.tag, ()):
                self.required(el, attr)
            if el.tag == "group":
                self.check(el)
                continue
            allowed = _CHILDREN.get(el.tag, {})
            for child in el:
                if child.tag not in allowed:
                    raise self.error(child, f"unsupported tag in <{el.tag}> (this subset reads: "
                                            f"{', '.join(sorted(allowed)) or 'none'})")
                self.check_attributes(child, allowed[child.tag])
                if len(child):
                    raise self.error(child[0], f"unsupported tag in <{child.tag}> (it takes none)")
                for attr in _REQUIRED.get(child.tag, ()):
                    self.required(child, attr)
                if child.tag == "param" and "from" in child.attrib and set(child.attrib) != {"from"}:
                    raise self.error(child, "'from' excludes 'name' and 'value'")
                if child.tag == "param" and "from" not in child.attrib and set(child.attrib) != {"name", "value"}:
                    raise self.error(child, "needs either 'from', or 'name' and 'value'")

    def actions(self, parent, scope: _Scope, nodes: list) -> None:
        """Run the actions under ``parent`` in order, appending the nodes they start to ``nodes``."""
        for el in parent:
            if not self.condition(el, scope):
                continue
            if el.tag == "group":
                self.actions(el, _Scope(dict(scope.variables), scope.namespace), nodes)
            elif el.tag == "arg":
                self.argument(el, scope)
            elif el.tag == "let":
                scope.variables[el.get("name")] = self.substitute(el, "value", scope)
            elif el.tag in ("push-ros-namespace", "push_ros_namespace"):
                scope.namespace = self.namespace(el, scope)
            else:
                node = self.node(el, scope)
                if not self.is_installed(node.package):
                    raise self.error(el, f"node {node.name or node.executable} ({node.package} "
                                         f"{node.executable}): package '{node.package}' not found (not in "
                                         "the ament index; ros2 launch fails here too)")
                nodes.append(node)

    def condition(self, el, scope: _Scope) -> bool:
        """Whether the action runs: its ``if``/``unless`` (launch's true/false/1/0, any case)."""
        if "if" in el.attrib and "unless" in el.attrib:
            raise self.error(el, "'if' and 'unless' exclude each other")
        for attr, wanted in (("if", True), ("unless", False)):
            if attr in el.attrib:
                value = self.substitute(el, attr, scope).strip().lower()
                if value not in ("true", "false", "1", "0"):
                    raise self.error(el, f"{attr}={el.get(attr)!r} gives {value!r}, not true/false/1/0")
                return (value in ("true", "1")) == wanted
        return True

    def argument(self, el, scope: _Scope) -> None:
        name = el.get("name")
        choices = [c.get("value") for c in el]
        if name not in scope.variables:
            if "default" not in el.attrib:
                description = el.get("description")
                raise self.error(el, f"required launch argument '{name}' was not given"
                                     + (f" ({description})" if description else ""))
            scope.variables[name] = self.substitute(el, "default", scope)
        if choices and scope.variables[name] not in choices:
            raise self.error(el, f"launch argument '{name}' is {scope.variables[name]!r}, "
                                 f"not one of {', '.join(choices)}")

    def namespace(self, el, scope: _Scope) -> str:
        """The ``namespace`` attribute joined to the namespace in force, as PushRosNamespace and
        launch_ros's Node do: absolute if it starts with '/', else appended; '' is none."""
        given = el.get("namespace")
        text = self.substitute(el, "namespace", scope)
        namespace = (text if text.startswith("/") else f"{scope.namespace}/{text}").rstrip("/")
        if namespace and not _NAMESPACE.match(namespace):
            raise self.error(el, f"namespace={given!r} gives {namespace!r} (in {scope.namespace or '/'}), "
                                 "not a valid ROS namespace")
        return namespace

    def node(self, el, scope: _Scope) -> NodeLaunch:
        package = self.substitute(el, "pkg", scope, required=True)
        executable = self.substitute(el, "exec", scope, required=True)
        name = self.substitute(el, "name", scope) if "name" in el.attrib else None
        if name is not None and not _NAME.match(name):
            raise self.error(el, f"node name {name!r} is not a valid ROS node name")
        output = self.substitute(el, "output", scope) if "output" in el.attrib else "log"
        if output not in _OUTPUTS:
            raise self.error(el, f"output={output!r}: not one of {', '.join(sorted(_OUTPUTS))}")
        namespace = self.namespace(el, scope) if "namespace" in el.attrib else scope.namespace
        files, params, remaps = [], [], []
        for child in el:
            if child.tag == "remap":
                remaps.append((self.substitute(child, "from", scope, required=True),
                               self.substitute(child, "to", scope, required=True)))
            elif "from" in child.attrib:
                file = self.substitute(child, "from", scope, required=True)
                if not Path(file).is_file():
                    raise self.error(child, f"parameter file {file} does not exist")
                files.append(file)
            else:
                params.append((self.substitute(child, "name", scope, required=True),
                               self.substitute(child, "value", scope, required=True)))
        return NodeLaunch(package, executable, name, namespace, tuple(files), tuple(params), tuple(remaps),
                          self.lines[el])

    def substitute(self, el, attr: str, scope: _Scope, required: bool = False) -> str:
        """The attribute's text with its substitutions (``$(var NAME)``, ``$(find-pkg-share PKG)``,
        ``$(file-content PATH)``, ``$(equals A B)``, ``$(not-equals A B)``, their arguments
        themselves substituted) replaced.

        ``required``: the attribute must be present and give a non-empty text (launch_ros
        refuses an empty parameter value, names and paths are never empty).
        """
        text = self.required(el, attr) if required else el.get(attr, "")
        if "\\" in text:
            raise self.error(el, f"{attr}={text!r}: escapes (backslashes) are outside this subset")
        value, end = self.parse_text(el, attr, text, 0, scope, inside=False)
        if required and not value:
            raise self.error(el, f"{attr}={text!r} is empty")
        return value

    def parse_text(self, el, attr: str, text: str, pos: int, scope: _Scope, inside: bool):
        """(value, end) of the text from ``pos``: plain characters and ``$(...)``; inside a
        substitution (an argument) it ends at whitespace or ')', outside at the end of the text."""
        out = []
        while pos < len(text):
            if text.startswith("$(", pos):
                value, pos = self.parse_substitution(el, attr, text, pos, scope)
                out.append(value)
                continue
            char = text[pos]
            if inside and (char.isspace() or char == ")"):
                break
            if inside and char in "'\"(":
                raise self.error(el, f"{attr}={text!r}: {char!r} in a substitution's argument is outside "
                                     "this subset (no quoting)")
            out.append(char)
            pos += 1
        return "".join(out), pos

    def parse_substitution(self, el, attr: str, text: str, pos: int, scope: _Scope):
        """(value, end) of the ``$(KIND ARG...)`` at ``pos``; each ARG may hold substitutions."""
        start, pos = pos, pos + 2
        args = []
        while True:
            while pos < len(text) and text[pos].isspace():
                pos += 1
            if pos >= len(text):
                raise self.error(el, f"{attr}={text!r}: unterminated substitution {text[start:]!r}")
            if text[pos] == ")":
                break
            arg, pos = self.parse_text(el, attr, text, pos, scope, inside=True)
            args.append(arg)
        body = text[start + 2:pos]
        return self.substitution(el, attr, body, args, scope), pos + 1

    def substitution(self, el, attr: str, body: str, args: list, scope: _Scope) -> str:
        """The value of ``$(body)``, whose words (kind first) evaluate to ``args``."""
        kind, *args = args or [""]
        if kind == "var" and len(args) == 1:
            if args[0] not in scope.variables:
                raise self.error(el, f"{attr}: $(var {args[0]}): no launch argument or let named "
                                     f"'{args[0]}' is set here")
            return scope.variables[args[0]]
        if kind == "find-pkg-share" and len(args) == 1:
            from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

            try:
                return get_package_share_directory(args[0])
            except PackageNotFoundError as err:
                raise self.error(el, f"{attr}: $(find-pkg-share {args[0]}): package not in the ament "
                                     "index") from err
            except ValueError as err:  # ament_index_python: not a valid package name
                raise self.error(el, f"{attr}: $(find-pkg-share {args[0]}): {err}") from err
        if kind in ("equals", "not-equals") and len(args) == 2:
            same = _launch_equal(*args)
            return "true" if same == (kind == "equals") else "false"
        if kind == "file-content" and len(args) == 1:
            try:
                return Path(args[0]).read_text()
            except OSError as err:
                raise self.error(el, f"{attr}: $(file-content {args[0]}): cannot read the file "
                                     f"({err.strerror or err})") from err
        raise self.error(el, f"{attr}: substitution $({body}) is outside this subset "
                             "(supported: $(var NAME), $(find-pkg-share PKG), $(file-content PATH), "
                             "$(equals A B), $(not-equals A B))")


def _launch_equal(left: str, right: str) -> bool:
    """``$(equals)``'s comparison in launch: as booleans if both are true/false/1/0 (any case),
    as numbers (math.isclose) if both are numbers, else as text."""
    booleans = {"true": True, "1": True, "false": False, "0": False}
    if left.lower() in booleans and right.lower() in booleans:
        return booleans[left.lower()] == booleans[right.lower()]
    try:
        return math.isclose(float(left), float(right))
    except ValueError:
        return left == right
