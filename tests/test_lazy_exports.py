"""Lazy package exports cannot flip: an exported name is the same object before and after every
submodule is imported, ``package.<submodule>`` is always the module, a name that is also a
submodule is refused, and each package's ``TYPE_CHECKING`` imports (for editors) list exactly
its lazy map."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from ddwmr_twin._lazy import exports

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "ddwmr_twin"


def _lazy_packages() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("__init__.py")
                  if "exports(__name__" in p.read_text(encoding="utf-8"))


def _name(init: Path) -> str:
    return ".".join(init.relative_to(REPO).parent.parts)


def _table(tree: ast.Module) -> dict[str, tuple[str, ...]]:
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "exports":
            return ast.literal_eval(node.args[1])
    raise AssertionError("no exports(...) call")


def _type_checking_imports(tree: ast.Module, package: str) -> set[tuple[str, str]]:
    out: set[tuple[str, str]] = set()
    for node in tree.body:
        if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom) and imp.module, ast.dump(imp)
                assert imp.module.startswith(package + "."), imp.module
                for alias in imp.names:
                    assert alias.asname == alias.name, alias.name   # re-exported as is
                    out.add((imp.module.removeprefix(package + "."), alias.name))
    return out


def test_every_lazy_package_found():
    names = {_name(p) for p in _lazy_packages()}
    assert {"ddwmr_twin", "ddwmr_twin.sim", "ddwmr_twin.tuning", "ddwmr_twin.controllers",
            "ddwmr_twin.plants.mujoco.plugin"} <= names


@pytest.mark.parametrize("init", _lazy_packages(), ids=_name)
def test_type_checking_imports_list_exactly_the_lazy_map(init):
    tree = ast.parse(init.read_text(encoding="utf-8"))
    table = _table(tree)
    want = {(module, name) for module, names in table.items() for name in names}
    assert _type_checking_imports(tree, _name(init)) == want


def test_a_name_that_is_also_a_submodule_is_refused():
    with pytest.raises(ValueError, match=r"'tune' are also submodules"):
        exports("ddwmr_twin.tuning", {"tune": ("tune",)})
    with pytest.raises(ValueError, match=r"'run' is exported by both 'a' and 'b'"):
        exports("ddwmr_twin.sim", {"a": ("run",), "b": ("run",)})


_FLIP_PROBE = r"""
import importlib, json, pkgutil, sys, types
import ddwmr_twin

pkgs = sys.argv[1:]
before = {}
for p in pkgs:
    mod = importlib.import_module(p)
    for name in mod.__all__:
        before[(p, name)] = getattr(mod, name)
# every module of the package, imported
for info in pkgutil.walk_packages(ddwmr_twin.__path__, "ddwmr_twin."):
    if info.name.endswith("__main__"):
        continue
    importlib.import_module(info.name)
bad = []
for (p, name), obj in before.items():
    now = getattr(sys.modules[p], name)
    if now is not obj or isinstance(now, types.ModuleType):
        bad.append(f"{p}.{name}: {obj!r} -> {now!r}")
for info in pkgutil.walk_packages(ddwmr_twin.__path__, "ddwmr_twin."):
    if info.name.endswith("__main__"):
        continue
    parent, _, child = info.name.rpartition(".")
    if getattr(sys.modules[parent], child) is not sys.modules[info.name]:
        bad.append(f"{info.name} is not the module")
print(json.dumps({"bad": bad, "names": len(before)}))
"""


def test_exported_names_do_not_flip_when_every_submodule_is_imported():
    """In a fresh interpreter: every exported name resolved first, then every module of the
    package imported (which sets ``package.<submodule>`` attributes), then resolved again."""
    pkgs = [_name(p) for p in _lazy_packages()]
    out = subprocess.run([sys.executable, "-c", _FLIP_PROBE, *pkgs], capture_output=True,
                         text=True, cwd=REPO, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["names"] > 100
    assert got["bad"] == []


def test_a_submodule_attribute_is_the_module_before_it_is_imported():
    code = ("import sys, ddwmr_twin.tuning as t, ddwmr_twin.sim as s\n"
            "assert 'ddwmr_twin.tuning.tune' not in sys.modules\n"
            "assert t.tune is sys.modules['ddwmr_twin.tuning.tune']\n"
            "assert s.metrics is sys.modules['ddwmr_twin.sim.metrics']\n"
            "from ddwmr_twin.tuning import tune\n"
            "assert tune is t.tune and callable(tune.tune)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]


def test_plugin_unavailable_lives_in_errors_and_keeps_its_old_import_paths():
    from ddwmr_twin.errors import PluginUnavailable, TwinError
    from ddwmr_twin.plants.mujoco.plugin import PluginUnavailable as via_package
    from ddwmr_twin.plants.mujoco.plugin.build import PluginUnavailable as via_build

    assert PluginUnavailable is via_package is via_build
    assert issubclass(PluginUnavailable, TwinError)
    assert PluginUnavailable.__module__ == "ddwmr_twin.errors"
