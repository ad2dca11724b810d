"""Static checks of launch/*.launch.py (launch and launch_ros exist only on a real ROS install).

Every executable a launch file starts must be a console_script of setup.py whose entry point
exists, and every package-share file it names must be installed by setup.py's data_files.
"""

from __future__ import annotations

import ast
import importlib
import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted((REPO / "launch").glob("*.launch.py"))
PACKAGE = "hydrodrive_ros"
# Keyword arguments of launch_ros.actions.Node in Jazzy (launch_ros 0.26) and of the launch actions used.
NODE_KEYWORDS = {"executable", "package", "name", "namespace", "exec_name", "parameters", "remappings",
                 "ros_arguments", "arguments", "output", "emulate_tty", "respawn", "respawn_delay", "condition"}
ALLOWED_IMPORTS = {"launch", "launch.actions", "launch.substitutions", "launch.launch_description_sources",
                   "launch_ros.actions", "launch_ros.substitutions", "os", "ament_index_python.packages"}


def _setup():
    from distutils.core import run_setup

    import setuptools  # noqa: F401  (provides distutils on Python >= 3.12)

    cwd = os.getcwd()
    os.chdir(REPO)
    try:
        return run_setup("setup.py", stop_after="config")
    finally:
        os.chdir(cwd)


@pytest.fixture(scope="module")
def installed() -> tuple[dict[str, str], set[str]]:
    """(console_scripts name -> 'module:function', installed share-relative paths such as 'share/pkg/config/x')."""
    dist = _setup()
    scripts = dict(s.replace(" ", "").split("=", 1) for s in dist.entry_points["console_scripts"])
    files = {f"{dest}/{Path(src).name}" for dest, sources in dist.data_files for src in sources}
    return scripts, files


def _constants(tree: ast.Module) -> dict[str, str]:
    return {t.id: node.value.value for node in tree.body if isinstance(node, ast.Assign)
            for t in node.targets if isinstance(t, ast.Name) and isinstance(node.value, ast.Constant)}


def _value(node: ast.AST, constants: dict[str, str]):
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name) and node.id in constants:
        return constants[node.id]
    return None


def _calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, "id", getattr(n.func, "attr", None)) == name]


def _share_paths(tree: ast.AST, constants: dict[str, str]) -> list[str]:
    """'share/<pkg>/a/b' for each PathJoinSubstitution([FindPackageShare(<pkg>), 'a', 'b'])."""
    paths = []
    for call in _calls(tree, "PathJoinSubstitution"):
        parts = call.args[0].elts
        head = parts[0]
        assert isinstance(head, ast.Call) and head.func.id == "FindPackageShare", ast.unparse(call)
        package = _value(head.args[0], constants)
        rest = [_value(p, constants) for p in parts[1:]]
        assert package and all(isinstance(r, str) for r in rest), f"non-constant path {ast.unparse(call)}"
        paths.append("/".join(["share", package, *rest]))
    return paths


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_is_well_formed(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in functions
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert imported <= ALLOWED_IMPORTS, f"unexpected imports {imported - ALLOWED_IMPORTS}"
    for call in _calls(tree, "Node"):
        keywords = {k.arg for k in call.keywords}
        assert keywords <= NODE_KEYWORDS, f"{path.name}: unknown Node() keywords {keywords - NODE_KEYWORDS}"
        assert {"package", "executable", "parameters"} <= keywords


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_everything_launched_is_installed(path: Path, installed):
    scripts, files = installed
    tree = ast.parse(path.read_text(), filename=str(path))
    constants = _constants(tree)
    nodes = _calls(tree, "Node")
    assert nodes, f"{path.name} starts no node"
    for call in nodes:
        kw = {k.arg: _value(k.value, constants) for k in call.keywords}
        assert kw["package"] == PACKAGE
        assert kw["executable"] in scripts, f"{path.name}: executable {kw['executable']!r} is not a console_script"
        module, function = scripts[kw["executable"]].split(":")
        assert callable(getattr(importlib.import_module(module), function)), scripts[kw["executable"]]
        # Every parameter the launch file sets by name is one the node's module declares.
        source = Path(importlib.import_module(module).__file__).read_text()
        for dictionary in (n for n in ast.walk(call) if isinstance(n, ast.Dict)):
            for key in dictionary.keys:
                name = _value(key, constants)
                assert f'"{name}"' in source or name == "use_sim_time", f"{module} has no parameter {name!r}"
    shared = _share_paths(tree, constants)
    assert shared, f"{path.name} names no package file"
    for share_path in shared:
        assert share_path in files, f"{path.name} names {share_path}, which setup.py does not install"
        assert (REPO / Path(share_path).relative_to(f"share/{PACKAGE}")).is_file()


def test_all_launch_files_are_installed(installed):
    _, files = installed
    for path in LAUNCH_FILES:
        assert f"share/{PACKAGE}/launch/{path.name}" in files


def test_sim_launch_adds_plant_sim_on_vcan0():
    tree = ast.parse((REPO / "launch" / "sim.launch.py").read_text())
    executables = {_value(k.value, _constants(tree)) for c in _calls(tree, "Node") for k in c.keywords
                   if k.arg == "executable"}
    assert executables == {"plant_sim"}
    defaults = {c.args[0].value: _value(k.value, {}) for c in _calls(tree, "DeclareLaunchArgument")
                for k in c.keywords if k.arg == "default_value"}
    assert defaults["channel"] == "vcan0"
    vehicle = ast.parse((REPO / "launch" / "vehicle.launch.py").read_text())
    defaults = {c.args[0].value: _value(k.value, {}) for c in _calls(vehicle, "DeclareLaunchArgument")
                for k in c.keywords if k.arg == "default_value"}
    assert defaults["channel"] == "can0" and defaults["interface"] == "socketcan"
    assert {_value(k.value, _constants(vehicle)) for c in _calls(vehicle, "Node") for k in c.keywords
            if k.arg == "executable"} == {"can_bridge", "controller"}


def test_launch_imports_are_exec_depends():
    import xml.etree.ElementTree as ET

    depends = {e.text for e in ET.parse(REPO / "package.xml").getroot() if e.tag in ("exec_depend", "depend")}
    assert "ros2launch" in depends  # provides `ros2 launch`
    for path in LAUNCH_FILES:
        tree = ast.parse(path.read_text())
        roots = {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)} - {"os"}
        assert roots <= depends, f"{path.name} imports {roots - depends}, not exec_depends of package.xml"
