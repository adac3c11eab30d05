"""Build ROS interface packages that PyPI lacks (control_msgs, tf2_msgs) from ``interfaces/``.

On a ROS 2 Jazzy install these packages come from rosdep and this script does nothing
for them. On the PyPI set-up (the ROS wheels in a virtual environment, no CMake) it does
what ``rosidl_generate_interfaces`` does in CMake, with the same generators the wheels
ship, called directly:

1. ``.msg`` / ``.action`` -> ``.idl`` (rosidl_adapter);
2. type descriptions and RIHS01 type hashes (rosidl_generator_type_description);
3. C structs, the C, Fast DDS and introspection type supports, the Python bindings;
4. plain ``gcc``/``g++ -fPIC`` into the libraries and Python extension modules, with
   RUNPATH ``$ORIGIN`` so they find each other without ``LD_LIBRARY_PATH``;
5. an install prefix laid out like a ROS one (``lib/``, ``lib/pythonX.Y/site-packages``,
   ``share/<pkg>`` with the definitions, ``share/ament_index``), which ``scripts/env.sh``
   puts on ``AMENT_PREFIX_PATH`` and ``PYTHONPATH``.

A stamp (the hash of the definitions, this script and the interpreter) makes a second run
with nothing changed a no-op. Usage: ``python scripts/build_interfaces.py PREFIX BUILD_DIR``.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import hashlib
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFINITIONS = REPO / "interfaces"
#: Packages to build, in dependency order, with the interface packages their definitions use.
PACKAGES = {
    "tf2_msgs": ("geometry_msgs", "std_msgs", "builtin_interfaces"),
    "control_msgs": ("trajectory_msgs", "geometry_msgs", "std_msgs", "builtin_interfaces", "action_msgs",
                     "unique_identifier_msgs", "service_msgs"),
}
#: The type supports an rmw may load; the C type support dispatches to them at run time.
TYPESUPPORTS = ("rosidl_typesupport_fastrtps_c", "rosidl_typesupport_introspection_c")
PYVER = f"python{sys.version_info.major}.{sys.version_info.minor}"


class BuildError(RuntimeError):
    """A step of the build failed; the message says which and why."""


@dataclass(frozen=True)
class Layout:
    """Where one package's files go: generated sources under ``build``, results under ``prefix``."""

    package: str
    prefix: Path
    build: Path

    @property
    def source(self) -> Path:
        return DEFINITIONS / self.package

    @property
    def gen(self) -> Path:
        return self.build / self.package

    @property
    def lib(self) -> Path:
        return self.prefix / "lib"

    @property
    def python(self) -> Path:
        return self.prefix / "lib" / PYVER / "site-packages" / self.package

    @property
    def share(self) -> Path:
        return self.prefix / "share" / self.package


def provided_elsewhere(package: str, prefix: Path) -> str | None:
    """The install prefix of ``package`` if the environment has it outside ``prefix`` (a ROS
    install, rosdep), else None."""
    for entry in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        root = Path(entry)
        if root.resolve() == prefix.resolve():
            continue
        if (root / "share" / "ament_index" / "resource_index" / "packages" / package).exists():
            return str(root)
    return None


def interface_files(layout: Layout) -> list[Path]:
    """The package's definitions, relative to its folder (``msg/X.msg``, ``action/Y.action``)."""
    files = sorted(p.relative_to(layout.source) for kind in ("msg", "srv", "action")
                   for p in (layout.source / kind).glob(f"*.{kind}"))
    if not files:
        raise BuildError(f"{layout.source}: no .msg, .srv or .action files")
    return files


def to_idl(layout: Layout, files: list[Path]) -> list[str]:
    """Step 1: each definition as .idl under gen/idl; returns rosidl's 'base:relative' tuples."""
    from rosidl_adapter.action import convert_action_to_idl
    from rosidl_adapter.msg import convert_msg_to_idl
    from rosidl_adapter.srv import convert_srv_to_idl

    convert = {".msg": convert_msg_to_idl, ".srv": convert_srv_to_idl, ".action": convert_action_to_idl}
    idl_root = layout.gen / "idl"
    tuples = []
    for rel in files:
        convert[rel.suffix](layout.source, layout.package, rel, idl_root / rel.parent)
        tuples.append(f"{idl_root}:{rel.with_suffix('.idl').as_posix()}")
    return tuples


def dependency_shares(dependencies) -> dict[str, Path]:
    """``share/<pkg>`` of each dependency, found through the ament index."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    shares = {}
    for dep in dependencies:
        try:
            shares[dep] = Path(get_package_share_directory(dep))
        except PackageNotFoundError as err:
            raise BuildError(f"dependency {dep} not found in the ament index (AMENT_PREFIX_PATH)") from err
    return shares


def type_descriptions(layout: Layout, idl_tuples: list[str], shares: dict[str, Path]) -> list[str]:
    """Step 2: type description JSON files (with the RIHS01 hashes) under gen/type_description."""
    from rosidl_generator_type_description import generate_type_hash

    args = {"package_name": layout.package, "output_dir": str(layout.gen / "type_description"),
            "idl_tuples": idl_tuples, "include_paths": [f"{dep}:{share}" for dep, share in shares.items()],
            "template_dir": "", "target_dependencies": []}
    args_file = layout.gen / "type_description_args.json"
    args_file.write_text(json.dumps(args))
    return [str(p) for p in generate_type_hash(str(args_file))]


def generate_sources(layout: Layout, idl_tuples: list[str], descriptions: list[str], shares: dict[str, Path]) -> None:
    """Step 3: every generator into gen/<generator>/<pkg>/ (the include layout the code expects)."""
    from rosidl_generator_c.cli import GenerateC
    from rosidl_generator_py.cli import GeneratePython
    from rosidl_typesupport_c.cli import GenerateCTypesupport
    from rosidl_typesupport_fastrtps_c.cli import GenerateFastRTPSCTypesupport
    from rosidl_typesupport_introspection_c.cli import GenerateIntrospectionCTypesupport

    generators = {
        "c": GenerateC("c"),
        "fastrtps_c": GenerateFastRTPSCTypesupport("fastrtps_c"),
        "introspection_c": GenerateIntrospectionCTypesupport("introspection_c"),
        "typesupport_c": GenerateCTypesupport("typesupport_c", typesupport_implementations=list(TYPESUPPORTS)),
        "py": GeneratePython("py", typesupport_implementations=["rosidl_typesupport_c", *TYPESUPPORTS]),
    }
    for name, generator in generators.items():
        extra = {"type_description_files": descriptions} if name == "c" else {}
        generator.generate(package_name=layout.package, interface_files=idl_tuples,
                           include_paths=[str(s) for s in shares.values()],
                           output_path=layout.gen / name / layout.package, **extra)


def _run(command: list[str]) -> None:
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise BuildError(f"{' '.join(command[:1])} failed ({done.returncode}) on {command[-1]}:\n"
                         f"{done.stderr.strip()}")


def compile_package(layout: Layout, dependencies, pool: concurrent.futures.Executor) -> None:
    """Step 4: objects in parallel, then the five libraries and the Python extension modules."""
    venv = Path(sys.prefix)
    pkg, gen = layout.package, layout.gen
    includes = [gen / "c", gen / "fastrtps_c", gen / "introspection_c", venv / "include",
                Path(sysconfig.get_paths()["include"])]
    includes += [p for p in (venv / "include").iterdir() if p.is_dir()]
    import numpy

    includes.append(Path(numpy.get_include()))
    flags = ["-fPIC", "-O1", "-w", *(f"-I{p}" for p in includes)]
    objects = gen / "obj"
    objects.mkdir(exist_ok=True)

    def compile_all(name: str, sources: list[Path], defines: list[str]) -> list[Path]:
        outs = []
        jobs = []
        for source in sources:
            out = objects / f"{name}__{source.stem}.o"
            compiler = "g++" if source.suffix == ".cpp" else "gcc"
            std = ["-std=c++17"] if compiler == "g++" else ["-std=c11"]
            jobs.append(pool.submit(_run, [compiler, *std, *flags, *defines, "-c", "-o", str(out), str(source)]))
            outs.append(out)
        for job in jobs:
            job.result()
        return outs

    def link(name: str, objs: list[Path], libs: list[str], out_dir: Path, file_name: str | None = None,
             no_as_needed: list[str] = ()) -> None:
        out = out_dir / (file_name or f"lib{pkg}__{name}.so")
        out_dir.mkdir(parents=True, exist_ok=True)
        origin = os.path.relpath(layout.lib, out_dir)
        rpath = "$ORIGIN" if origin == "." else f"$ORIGIN:$ORIGIN/{origin}"
        command = ["g++", "-shared", "-o", str(out), *map(str, objs), f"-L{layout.lib}", f"-L{venv / 'lib'}",
                   f"-Wl,-rpath,{rpath}", "-Wl,--enable-new-dtags"]
        if no_as_needed:
            command += ["-Wl,--no-as-needed", *no_as_needed, "-Wl,--as-needed"]
        _run(command + [f"-l{lib}" for lib in libs])

    c_src = sorted((gen / "c" / pkg).rglob("*.c"))
    lib_c = f"{pkg}__rosidl_generator_c"
    dep_libs = lambda suffix: [f"{dep}__{suffix}" for dep in dependencies]  # noqa: E731
    link("rosidl_generator_c", compile_all("c", c_src, [f"-DROSIDL_GENERATOR_C_BUILDING_DLL_{pkg}"]),
         [*dep_libs("rosidl_generator_c"), "rosidl_runtime_c", "rcutils"], layout.lib)

    intro_src = sorted((gen / "introspection_c" / pkg).rglob("*.c"))
    link("rosidl_typesupport_introspection_c",
         compile_all("introspection_c", intro_src, [f"-DROSIDL_TYPESUPPORT_INTROSPECTION_C_BUILDING_DLL_{pkg}"]),
         [lib_c, *dep_libs("rosidl_typesupport_introspection_c"), "rosidl_typesupport_introspection_c",
          "rosidl_runtime_c", "rcutils"], layout.lib)

    fast_src = sorted((gen / "fastrtps_c" / pkg).rglob("*.cpp"))
    link("rosidl_typesupport_fastrtps_c",
         compile_all("fastrtps_c", fast_src, [f"-DROSIDL_TYPESUPPORT_FASTRTPS_C_BUILDING_DLL_{pkg}"]),
         [lib_c, *dep_libs("rosidl_typesupport_fastrtps_c"), *dep_libs("rosidl_generator_c"),
          "rosidl_typesupport_fastrtps_c", "rosidl_typesupport_fastrtps_cpp", "fastcdr", "rmw",
          "rosidl_runtime_c", "rcutils"], layout.lib)

    ts_src = sorted((gen / "typesupport_c" / pkg).rglob("*.cpp"))
    link("rosidl_typesupport_c",
         compile_all("typesupport_c", ts_src, [f"-DROSIDL_TYPESUPPORT_C_BUILDING_DLL_{pkg}"]),
         [lib_c, *dep_libs("rosidl_typesupport_c"), "rosidl_typesupport_c", "rosidl_runtime_c", "rcpputils",
          "rcutils"], layout.lib,
         no_as_needed=[f"-l{pkg}__{ts}" for ts in TYPESUPPORTS])

    py_gen = gen / "py" / pkg
    py_src = sorted(p for p in py_gen.rglob("*_s.c"))
    link("rosidl_generator_py", compile_all("py", py_src, []),
         [lib_c, *dep_libs("rosidl_generator_py"), *dep_libs("rosidl_generator_c"), "rosidl_runtime_c",
          "rcutils"], layout.lib)

    layout.python.mkdir(parents=True, exist_ok=True)
    for ts in ("rosidl_typesupport_c", *TYPESUPPORTS):
        entry = py_gen / f"_{pkg}_s.ep.{ts}.c"
        objs = compile_all(f"ep_{ts}", [entry], [])
        link(ts, objs, [f"{pkg}__rosidl_generator_py", f"{pkg}__{ts}", lib_c, *dep_libs("rosidl_generator_py"),
                        "rosidl_runtime_c", "rcutils"],
             layout.python, file_name=f"{pkg}_s__{ts}{sysconfig.get_config_var('EXT_SUFFIX')}")


def install_package(layout: Layout, files: list[Path], descriptions: list[str]) -> None:
    """Step 5: the Python package, the definitions and the ament index entries."""
    for source in (layout.gen / "py" / layout.package).rglob("*.py"):
        target = layout.python / source.relative_to(layout.gen / "py" / layout.package)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source, target)
    (layout.python / "__init__.py").touch()
    layout.share.mkdir(parents=True, exist_ok=True)
    shutil.copy2(layout.source / "package.xml", layout.share / "package.xml")
    for rel in files:
        (layout.share / rel.parent).mkdir(parents=True, exist_ok=True)
        shutil.copy2(layout.source / rel, layout.share / rel)
        shutil.copy2(layout.gen / "idl" / rel.with_suffix(".idl"), layout.share / rel.with_suffix(".idl"))
    for description in map(Path, descriptions):
        shutil.copy2(description, layout.share / description.parent.name / description.name)
    index = layout.prefix / "share" / "ament_index" / "resource_index"
    for resource, content in (("packages", ""),
                              ("rosidl_interfaces", "\n".join(
                                  [r.as_posix() for r in files] + [r.with_suffix(".idl").as_posix() for r in files]))):
        (index / resource).mkdir(parents=True, exist_ok=True)
        (index / resource / layout.package).write_text(content)


def build(package: str, prefix: Path, build_dir: Path, pool) -> None:
    layout = Layout(package, prefix, build_dir)
    shutil.rmtree(layout.gen, ignore_errors=True)
    layout.gen.mkdir(parents=True)
    files = interface_files(layout)
    shares = dependency_shares(PACKAGES[package])
    # The generators print a line per file: kept in the build folder, not on the console.
    with open(layout.gen / "generate.log", "w") as log, contextlib.redirect_stdout(log):
        idl_tuples = to_idl(layout, files)
        descriptions = type_descriptions(layout, idl_tuples, shares)
        generate_sources(layout, idl_tuples, descriptions, shares)
    compile_package(layout, PACKAGES[package], pool)
    install_package(layout, files, descriptions)


def stamp_of() -> str:
    digest = hashlib.sha256(Path(__file__).read_bytes())
    digest.update(sys.version.encode())
    for path in sorted(DEFINITIONS.rglob("*")):
        if path.is_file():
            digest.update(path.relative_to(DEFINITIONS).as_posix().encode() + path.read_bytes())
    return digest.hexdigest()


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: build_interfaces.py PREFIX BUILD_DIR", file=sys.stderr)
        return 2
    prefix, build_dir = (Path(a).resolve() for a in argv)
    # The generators look their templates up in the ament index: the venv's share/.
    os.environ["AMENT_PREFIX_PATH"] = os.pathsep.join(
        filter(None, [sys.prefix, *os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)]))
    wanted = []
    for package in PACKAGES:
        elsewhere = provided_elsewhere(package, prefix)
        if elsewhere:
            print(f"interfaces: {package} is installed in {elsewhere}: not built")
        else:
            wanted.append(package)
    stamp_file = prefix / ".cea_arm_interfaces"
    stamp = stamp_of() + " " + " ".join(wanted)
    if not wanted:
        return 0
    if stamp_file.exists() and stamp_file.read_text() == stamp:
        print(f"interfaces: {', '.join(wanted)} up to date in {prefix}")
        return 0
    started = time.monotonic()
    # Built beside the prefix and swapped in whole: an interrupted build leaves the old one.
    staging = prefix.with_name(prefix.name + ".partial")
    shutil.rmtree(staging, ignore_errors=True)
    build_dir.mkdir(parents=True, exist_ok=True)
    try:
        with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
            for package in wanted:
                build(package, staging, build_dir, pool)
    except BuildError as err:
        print(f"interfaces: {err}", file=sys.stderr)
        return 1
    (staging / stamp_file.name).write_text(stamp)
    shutil.rmtree(prefix, ignore_errors=True)
    staging.rename(prefix)
    print(f"interfaces: built {', '.join(wanted)} into {prefix} in {time.monotonic() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
