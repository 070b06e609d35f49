"""Which controller runs: a scenario's ``[controller] type`` resolved to a class and built.

``type`` is one of

- ``"paper"`` (default): the paper's cascaded controller (:mod:`.cascaded`), with the
  settings of the ``[controller]`` table — built exactly as before there were others;
- ``"kanayama"``: Kanayama's kinematic law over the same inner loop (:mod:`.kanayama`);
- ``"mpc"``: the nonlinear MPC (:mod:`.mpc`, needs casadi);
- ``"package.module:Class"``: a class of an importable module;
- ``"file.py:Class"``: a class of a Python file, the path relative to the scenario file (to
  the current folder for a scenario built in code or a path given on the command line).

A file is code the user named on purpose: it is imported once per process (again if it
changes) and :func:`describe` says which file was loaded. Every non-paper controller is
constructed ``Class(*, params, reference, rate_hz, options)`` (:mod:`.base`).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from ddwmr_twin.controllers.cascaded import CascadedController
from ddwmr_twin.controllers.config import ControllerConfig, ControllerType, parse_controller_type
from ddwmr_twin.errors import ControllerError, ParameterError, ScenarioError, TwinError
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.model.references import Reference

__all__ = ["ResolvedController", "design_params", "resolve", "resolve_for", "build",
           "describe", "check", "base_dir_of"]


@dataclass(frozen=True)
class ResolvedController:
    """A controller type resolved to its class.

    Attributes:
        type: the ``type`` string as written (what reports call the controller).
        cls: the class (for ``"paper"``: :class:`CascadedController`).
        source: the file that was loaded (``file.py:Class``), the module's file
            (``module:Class``), or ``None`` for a built-in.
        builtin: whether it is one of the built-ins.
    """

    type: str
    cls: type
    source: str | None
    builtin: bool


def design_params(scenario: Any) -> RobotParams:
    """The parameters controllers are designed on for ``scenario``: its design model
    (``[controller_model]``, by default the plant's parameters)."""
    return scenario.controller_params


def base_dir_of(scenario: Any) -> Path:
    """Folder that relative controller file paths of ``scenario`` are taken from: the
    scenario file's folder, else the current folder."""
    source = getattr(scenario, "source", None)
    return Path(source).resolve().parent if source else Path.cwd()


_FILES: dict[tuple[str, int, int], ModuleType] = {}


def _load_file(path: Path, spec_text: str) -> ModuleType:
    try:
        st = path.stat()
    except OSError:
        raise ScenarioError(f"controller.type {spec_text!r}: file {str(path)!r} does not "
                            "exist") from None
    if not path.is_file():
        raise ScenarioError(f"controller.type {spec_text!r}: {str(path)!r} is not a file")
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key in _FILES:
        return _FILES[key]
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:10]
    name = f"ddwmr_user_controller_{path.stem if path.stem.isidentifier() else 'file'}_{digest}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ScenarioError(f"controller.type {spec_text!r}: cannot load {str(path)!r}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module      # dataclasses and pickling look the module up by name
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        sys.modules.pop(name, None)
        raise ScenarioError(f"controller.type {spec_text!r}: importing {str(path)!r} failed: "
                            f"{type(exc).__name__}: {exc}") from None
    _FILES[key] = module
    return module


def _load_module(target: str, spec_text: str) -> ModuleType:
    try:
        return importlib.import_module(target)
    except Exception as exc:
        raise ScenarioError(f"controller.type {spec_text!r}: cannot import module {target!r}: "
                            f"{type(exc).__name__}: {exc}") from None


def _builtin(name: str) -> type:
    if name == "paper":
        return CascadedController
    if name == "kanayama":
        from ddwmr_twin.controllers.kanayama import KanayamaController  # lazy: start-up

        return KanayamaController
    try:
        from ddwmr_twin.controllers.mpc import MpcController  # lazy: casadi loads on use
    except ImportError as exc:
        raise ScenarioError(f"controller.type 'mpc' needs casadi ({exc}); pip install "
                            "'casadi>=3.6,<4'") from None
    return MpcController


def resolve(type_text: str, *, base_dir: Path | None = None) -> ResolvedController:
    """Resolve a controller ``type`` to its class (importing a module or file if named).

    Args:
        type_text: the ``type`` string.
        base_dir: folder of relative file paths (default: the current folder).

    Raises:
        ScenarioError: an unknown name, a missing file or class, a file or module that does
            not import, or a class without an ``update`` method (one line, exit 2).
    """
    try:
        parsed: ControllerType = parse_controller_type(type_text)
    except ParameterError as exc:
        raise ScenarioError(str(exc)) from None
    if parsed.kind == "builtin":
        return ResolvedController(type_text, _builtin(parsed.target), None, True)
    if parsed.kind == "file":
        path = Path(parsed.target).expanduser()
        if not path.is_absolute():
            path = (base_dir if base_dir is not None else Path.cwd()) / path
        module = _load_file(path.resolve(), type_text)
        source: str | None = str(path.resolve())
    else:
        module = _load_module(parsed.target, type_text)
        source = getattr(module, "__file__", None)
    cls = getattr(module, parsed.attribute or "", None)
    where = source or parsed.target
    if cls is None:
        found = sorted(n for n, v in vars(module).items()
                       if inspect.isclass(v) and callable(getattr(v, "update", None))
                       and getattr(v, "__module__", None) == module.__name__)
        hint = f"; it defines {', '.join(found)}" if found else ""
        raise ScenarioError(f"controller.type {type_text!r}: {where!r} has no class "
                            f"{parsed.attribute!r}{hint}")
    if not inspect.isclass(cls):
        raise ScenarioError(f"controller.type {type_text!r}: {parsed.attribute!r} in "
                            f"{where!r} is not a class")
    if not callable(getattr(cls, "update", None)):
        raise ScenarioError(f"controller.type {type_text!r}: class {parsed.attribute!r} has no "
                            "update(t_s, reading) method")
    return ResolvedController(type_text, cls, source, False)


def resolve_for(scenario: Any) -> ResolvedController:
    """:func:`resolve` of ``scenario.controller.type`` with the scenario's base folder."""
    return resolve(scenario.controller.type, base_dir=base_dir_of(scenario))


def describe(resolved: ResolvedController) -> str:
    """One line for people: which controller, and which file was loaded for it."""
    if resolved.builtin:
        return f"controller {resolved.type} (built-in)"
    return f"controller {resolved.type!r}: class {resolved.cls.__qualname__} loaded from " \
           f"{resolved.source}"


def check(scenario: Any) -> ResolvedController:
    """Resolve the scenario's controller and check a built-in's options, before any run.

    Raises:
        ScenarioError: as :func:`resolve`, or a bad ``[controller.options]`` of a built-in.
    """
    resolved = resolve_for(scenario)
    checker = getattr(resolved.cls, "check_options", None) if resolved.builtin else None
    if checker is not None:
        try:
            checker(scenario.controller.options)
        except ParameterError as exc:
            raise ScenarioError(str(exc)) from None
    return resolved


def build(scenario: Any, *, nominal: RobotParams | None = None,
          resolved: ResolvedController | None = None,
          latency_periods: int = 0) -> tuple[Any, ResolvedController]:
    """The controller of ``scenario`` (tracking mode), designed on ``nominal`` (default:
    :func:`design_params`), and what it resolved to.

    Raises:
        ScenarioError: see :func:`resolve`; or the constructor refused its options or
            parameters (it raised ScenarioError or ParameterError).
        ControllerError: the constructor raised anything else.
    """
    res = resolved if resolved is not None else resolve_for(scenario)
    params = nominal if nominal is not None else design_params(scenario)
    cfg: ControllerConfig = scenario.controller
    reference: Reference = scenario.reference
    if res.builtin and res.type == "paper":
        return CascadedController(params, reference, cfg,
                                  latency_periods=latency_periods), res
    try:
        ctrl = res.cls(params=params, reference=reference, rate_hz=cfg.rate_hz,
                       options=dict(cfg.options))
    except (ScenarioError, ParameterError) as exc:
        raise ScenarioError(f"controller {res.type}: {exc}") from None
    except TwinError:
        raise
    except Exception as exc:
        raise ControllerError(f"controller {res.type!r} failed at construction: "
                              f"{type(exc).__name__}: {exc}", controller=res.type,
                              time_s=None) from exc
    return ctrl, res
