"""How the stack's entry scripts run their rclpy nodes (imports rclpy).

Entry points
------------
:func:`declare_settings`
    Declare one ROS parameter per field of a frozen settings dataclass (nested dataclasses become
    dotted names: ``gains.k_x``), with the field's default, and build the dataclass from the values with
    :func:`formation_planner.config.from_mapping` (so a bad value raises an error naming the parameter
    and the value). The node names the parameters that are safe to change while it runs (``live``);
    every other one is declared read-only (``ParameterDescriptor.read_only``: a set is refused). A set
    of live parameters is validated the same way, whole settings at once, in the node's
    set-parameters callback (a bad value is refused with the reason in ``SetParametersResult.reason``)
    and handed to the node's ``apply`` once it is stored.
:class:`SettingsParameters`
    The pure part of that (no rclpy): parameter names, defaults, which are live, and
    :meth:`SettingsParameters.propose` (the settings a set would give, or the reason it is refused).
:func:`run_nodes`
    The ros2/examples ``executors/composed.py`` pattern: ``rclpy.init(args=sys.argv)`` (so
    ``--ros-args --params-file FILE`` and ``-r __ns:=/x`` work), build the nodes, spin them, and clean up
    in ``finally`` with ``rclpy.try_shutdown()``. SIGINT and SIGTERM are handled here rather than by
    rclpy, so that each node's ``on_shutdown()`` (the driver's zero command and motor stop) runs while
    the context is still valid, before the nodes are destroyed.
:func:`node_main`
    The whole ``main`` of a node script: ``-h``/``--help`` prints its docstring, other options before
    ``--ros-args`` are refused (exit 2), the rest goes to :func:`run_nodes`.
:func:`init_rclpy`
    ``rclpy.init`` for an entry script: a ``--params-file`` that is missing, unreadable, binary, not
    UTF-8 or not YAML, and ROS arguments rcl cannot parse, print ``prog: error: ...`` (exit 2 for the
    caller) instead of a traceback.
"""

from __future__ import annotations

import dataclasses
import os
import re
import signal
import sys
import threading
import traceback
import typing
from collections.abc import Callable, Mapping, Sequence
from enum import Enum
from types import FrameType, UnionType
from typing import Any, TypeVar

T = TypeVar("T")

#: Seconds the rclpy/DDS teardown may take after the nodes' shutdown hooks before the process exits
#: anyway (with its status): a hang there must not end in a SIGKILL.
TEARDOWN_TIMEOUT_S = 3.0


def _field_type(tp: Any) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0]
    return tp


def settings_parameters(cls: type, prefix: str = "") -> dict[str, tuple[Any, str]]:
    """``{parameter name: (default, description)}`` of a settings dataclass (nested ones flattened)."""
    assert dataclasses.is_dataclass(cls)
    hints = typing.get_type_hints(cls)
    out: dict[str, tuple[Any, str]] = {}
    for f in dataclasses.fields(cls):
        tp = _field_type(hints[f.name])
        name = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(tp) and isinstance(tp, type):
            out.update(settings_parameters(tp, name + "."))
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            raise TypeError(f"settings field {name} needs a default to become a ROS parameter")
        if isinstance(default, Enum):
            default = default.value
        if isinstance(default, tuple):
            default = list(default)
        out[name] = (default, str(f.metadata.get("doc", "")))
    return out


def _nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in flat.items():
        parts = k.split(".")
        d = out
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = v
    return out


def _plain_value(v: Any) -> Any:
    """A parameter value as from_mapping wants it (rclpy gives arrays as ``array.array``)."""
    if isinstance(v, (list, tuple)) or type(v).__name__ == "array":
        return list(v)
    return v


def _constraints(cls: type, prefix: str = "") -> dict[str, str]:
    """``{parameter name: "> 0, <= 100"}`` from the fields' range metadata (for the descriptors)."""
    hints = typing.get_type_hints(cls)
    out: dict[str, str] = {}
    for f in dataclasses.fields(cls):
        tp = _field_type(hints[f.name])
        name = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(tp) and isinstance(tp, type):
            out.update(_constraints(tp, name + "."))
            continue
        parts = [f"{op} {f.metadata[k]}" for k, op in _OPS if k in f.metadata]
        if "choices" in f.metadata:
            parts.append(f"one of {list(f.metadata['choices'])}")
        out[name] = ", ".join(parts)
    return out


_OPS = (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))


class SettingsParameters(typing.Generic[T]):
    """The ROS parameters of a settings dataclass ``cls`` and which of them may change at run time.

    Parameters
    ----------
    cls : type
        A frozen settings dataclass (every field with a default; nested dataclasses are flattened into
        dotted names).
    live : iterable of str
        Parameters safe to change while the node runs: full names (``limits.v_max``) or the name of a
        nested dataclass field for all of its fields (``gains``). Every other one is read-only.
    where : str
        Prefix of error messages (the node's name).

    Raises
    ------
    TypeError
        For a ``live`` entry that names no parameter (a programming error).
    """

    def __init__(self, cls: type[T], live: typing.Iterable[str] = (), where: str = "parameters") -> None:
        self.cls = cls
        self.where = where
        self.declared = settings_parameters(cls)
        self.constraints = _constraints(cls)
        names = set(self.declared)
        chosen: set[str] = set()
        for entry in live:
            hit = {n for n in names if n == entry or n.startswith(entry.rstrip(".") + ".")}
            if not hit:
                raise TypeError(f"{cls.__name__}: live parameter {entry!r} is not a parameter")
            chosen |= hit
        self.live: frozenset[str] = frozenset(chosen)
        self.values: dict[str, Any] = {}
        self.settings: T | None = None

    def read_only(self, name: str) -> bool:
        return name not in self.live

    def build(self, values: Mapping[str, Any]) -> T:
        """The settings of these parameter values (``{name: value}``, every declared name).

        Raises
        ------
        formation_planner.exceptions.ScenarioError
            Naming the parameter and the value (``where: parameter limits.v_max must be > 0.0, got
            -1``).
        """
        from formation_planner.config import from_mapping
        from formation_planner.exceptions import ScenarioError

        try:
            return from_mapping(
                self.cls, _nest({k: _plain_value(v) for k, v in values.items()}), "parameters"
            )
        except ScenarioError as ex:  # "parameters.limits.v_max must be ..." -> "parameter limits.v_max ..."
            msg = str(ex).replace("parameters.", "parameter ", 1)
            raise ScenarioError(f"{self.where}: {msg}") from None

    def start(self, values: Mapping[str, Any]) -> T:
        """The settings the node starts with (the declared values); raises like :meth:`build`."""
        settings = self.build(values)
        self.values = {k: _plain_value(v) for k, v in values.items()}
        self.settings = settings
        return settings

    def propose(self, changes: Mapping[str, Any]) -> tuple[T | None, str]:
        """What a set of ``{name: value}`` would give: ``(settings, "")``, or ``(None, reason)``.

        Names this class did not declare are ignored (other parameters of the node, e.g.
        ``use_sim_time``); a read-only one is refused (rclpy refuses those before asking, this is the
        same rule for callers without rclpy).
        """
        mine = {k: _plain_value(v) for k, v in changes.items() if k in self.declared}
        fixed = sorted(k for k in mine if k not in self.live)
        if fixed:
            return None, f"read-only parameter(s) {fixed}: set at start-up only (restart the node)"
        if not mine:
            assert self.settings is not None
            return self.settings, ""
        from formation_planner.exceptions import FormationError

        try:
            return self.build({**self.values, **mine}), ""
        except (FormationError, ValueError) as ex:
            return None, str(ex)

    def commit(self, changes: Mapping[str, Any], settings: T) -> dict[str, Any]:
        """Record an accepted set; returns the changed ``{name: value}`` of this class's parameters."""
        mine = {k: _plain_value(v) for k, v in changes.items() if k in self.declared}
        self.values.update(mine)
        self.settings = settings
        return mine


def declare_settings(
    node: Any,
    cls: type[T],
    where: str = "parameters",
    live: typing.Iterable[str] = (),
    apply: Callable[[T, Mapping[str, Any]], None] | None = None,
    check: Callable[[T, Mapping[str, Any]], str | None] | None = None,
) -> T:
    """Declare ``cls``'s fields as parameters of ``node`` and return the validated settings.

    Parameters take any type on the wire (``dynamic_typing``): the value is checked by
    ``from_mapping``, which accepts ``1`` for a float and names the parameter in its error.

    Parameters
    ----------
    node : rclpy.node.Node
    cls : type
        The settings dataclass.
    where : str
        Prefix of error messages (the node's name).
    live : iterable of str
        Parameters that may change while the node runs (see :class:`SettingsParameters`); every other
        parameter is declared read-only. A set of live ones is validated with the whole settings (and
        by ``check``) in the node's on-set-parameters callback and refused with the reason, else stored
        and passed to ``apply``.
    apply : callable ``(settings, changed)``, optional
        Called after an accepted set (post-set callback, on the executor thread that served the
        request) with the new settings and the changed ``{name: value}``: the node swaps them into its
        pure core under its own lock. Required when ``live`` is not empty.
    check : callable ``(settings, changed) -> reason or None``, optional
        A node's own refusal (a change the node cannot apply while running), checked after the values.

    Raises
    ------
    formation_planner.exceptions.ScenarioError
        For a value of the wrong type or out of range (message: parameter name and value).
    """
    from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
    from rclpy.parameter import Parameter

    params = SettingsParameters(cls, live, where)
    if params.live and apply is None:
        raise TypeError("declare_settings: live parameters need an apply callback")
    values: dict[str, Any] = {}
    for name, (default, doc) in params.declared.items():
        ro = params.read_only(name)
        note = "read-only: set at start-up" if ro else "live: may be set while the node runs"
        rng = params.constraints.get(name, "")
        text = f"{doc} ({note})" if doc else f"({note})"
        if isinstance(default, list) and not default:
            desc = ParameterDescriptor(description=text, read_only=ro, additional_constraints=rng)
            p = node.declare_parameter(name, Parameter.Type.STRING_ARRAY, desc)
            v = p.value if p.value is not None else []
        else:
            desc = ParameterDescriptor(
                description=text, dynamic_typing=True, read_only=ro, additional_constraints=rng
            )
            p = node.declare_parameter(name, None if default is None else default, desc)
            v = p.value
        values[name] = v
    settings = params.start(values)
    if not params.live:
        return settings

    def on_set(parameters: list[Any]) -> Any:
        changes = {p.name: p.value for p in parameters}
        new, why = params.propose(changes)
        if new is None:
            return SetParametersResult(successful=False, reason=why)
        if check is not None:
            changed = {k: v for k, v in changes.items() if k in params.declared}
            refusal = check(new, changed) if changed else None
            if refusal:
                return SetParametersResult(successful=False, reason=f"{where}: {refusal}")
        return SetParametersResult(successful=True)

    def post_set(parameters: list[Any]) -> None:
        changes = {p.name: p.value for p in parameters}
        new, why = params.propose(changes)
        if new is None:  # cannot happen: on_set accepted the same values
            node.get_logger().error(f"parameters stored but not applied: {why}")
            return
        changed = params.commit(changes, new)
        if changed:
            assert apply is not None
            apply(new, changed)
            node.get_logger().info(
                "parameters set: " + ", ".join(f"{k}={v!r}" for k, v in sorted(changed.items()))
            )

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(post_set)
    return settings


def params_file_error(args: Sequence[str]) -> str | None:
    """What is wrong with a ``--params-file`` among ``args`` (the ROS arguments), or None.

    Each file must be readable UTF-8 YAML whose top level is a mapping (rcl then checks the node
    names and ``ros__parameters``); checking it here gives a one-line reason where rcl would print a
    parse error of its own and raise.
    """
    from formation_planner.config import Validator

    v = Validator(ValueError)
    a = list(args)
    for i, arg in enumerate(a):
        if arg != "--params-file":
            continue
        if i + 1 >= len(a) or a[i + 1].startswith("-"):
            return "--params-file needs a file name"
        try:
            v.load_yaml(a[i + 1])
        except ValueError as ex:
            return f"--params-file: {ex}"
    return None


_RCL_LOCATION = re.compile(r",? at /\S+:\d+")


def rcl_error_text(ex: BaseException) -> str:
    """The first line of an rcl error, without rcl's source locations."""
    text = (str(ex).splitlines() or [type(ex).__name__])[0]
    text = _RCL_LOCATION.sub("", text).removeprefix("failed to initialize rcl: ")
    return text


def init_rclpy(prog: str, args: Sequence[str], **kwargs: Any) -> bool:
    """``rclpy.init(args=args, **kwargs)``; False (after printing ``prog: error: ...``) for a bad
    ``--params-file`` or ROS arguments rcl cannot parse."""
    import rclpy

    err = params_file_error(args)
    if err is not None:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return False
    from rclpy.logging import LoggingSeverity, get_logger_level, set_logger_level

    # rcl logs "Failed to parse global arguments" itself before raising: keep the one line below
    saved = get_logger_level("rcl")
    set_logger_level("rcl", LoggingSeverity.FATAL)
    try:
        rclpy.init(args=list(args), **kwargs)
    except RuntimeError as ex:  # rclpy's RCLError: a remap, parameter or params file rcl refuses
        print(f"{prog}: error: bad ROS arguments: {rcl_error_text(ex)}", file=sys.stderr)
        return False
    finally:
        if get_logger_level("rcl") == LoggingSeverity.FATAL:  # not set by --log-level meanwhile
            set_logger_level("rcl", saved)
    return True


class _Stop:
    def __init__(self) -> None:
        self.event = threading.Event()
        self.signal: int | None = None
        self.error: BaseException | None = None

    def handler(self, signum: int, frame: FrameType | None) -> None:
        self.signal = signum
        self.event.set()


def run_nodes(
    prog: str,
    build: Callable[[], Sequence[Any]],
    argv: Sequence[str] | None = None,
    multithreaded: bool = False,
    num_threads: int | None = None,
    errors: tuple[type[BaseException], ...] = (),
) -> int:
    """Initialise rclpy with ``argv`` (default ``sys.argv``), build and spin nodes until SIGINT/SIGTERM.

    ``build`` returns the nodes; a node may define ``on_shutdown()`` (called first on exit, while
    publishing still works) and a ``done`` attribute (the nodes stop once one of them is done).
    Exceptions of the types in ``errors`` (and ``FormationError``) raised while
    building print ``prog: error: message`` and return 2, without a traceback.

    Returns the exit status: 0 after a signal or an external shutdown, 1 when a callback raised.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from formation_planner.exceptions import FormationError

    args = list(sys.argv if argv is None else argv)
    stop = _Stop()
    old = {s: signal.signal(s, stop.handler) for s in (signal.SIGINT, signal.SIGTERM)}
    nodes: list[Any] = []
    executor: Any = None
    spinner: threading.Thread | None = None
    status = 0
    try:
        if not init_rclpy(prog, args, signal_handler_options=SignalHandlerOptions.NO):
            return 2
        try:
            nodes = list(build())
        except (FormationError, *errors) as ex:  # type: ignore[misc]
            print(f"{prog}: error: {ex}", file=sys.stderr)
            return 2
        executor = (
            MultiThreadedExecutor(num_threads=num_threads) if multithreaded else SingleThreadedExecutor()
        )
        for n in nodes:
            executor.add_node(n)

        def spin() -> None:
            try:
                executor.spin()
            except ExternalShutdownException:
                pass
            except BaseException as ex:  # a callback raised: report it and stop the process
                stop.error = ex
                traceback.print_exc()
            finally:
                stop.event.set()

        spinner = threading.Thread(target=spin, name=f"{prog}-executor", daemon=True)
        spinner.start()
        while not stop.event.wait(0.1):
            if not rclpy.ok() or any(getattr(n, "done", False) for n in nodes):
                break
        if stop.error is not None:
            status = 1
    finally:
        for n in reversed(nodes):
            hook = getattr(n, "on_shutdown", None)
            if callable(hook):
                try:
                    hook()
                except Exception:
                    traceback.print_exc()
        # The shutdown hooks (zero command, motors stopped) have run. Tearing down rclpy and DDS
        # normally takes a fraction of a second, but can hang on a loaded machine; a hang must not
        # turn a clean stop into a SIGKILL, so a watchdog ends the process with its status.
        final = {"status": status}
        watchdog = threading.Timer(TEARDOWN_TIMEOUT_S, lambda: os._exit(final["status"]))
        watchdog.daemon = True
        watchdog.start()
        if executor is not None:
            executor.shutdown(timeout_sec=2.0)
        if spinner is not None:
            spinner.join(timeout=2.0)
        # rclpy's Executor.shutdown does not wait for callbacks still running on a
        # MultiThreadedExecutor's pool (rclpy 7.1: it sets _is_shutdown, then tests it); wait for them
        # before the nodes are destroyed under them.
        pool = getattr(executor, "_executor", None)
        if pool is not None and hasattr(pool, "shutdown"):
            pool.shutdown(wait=True)
        for n in nodes:
            try:
                n.destroy_node()
            except Exception:
                traceback.print_exc()
        rclpy.try_shutdown()
        watchdog.cancel()
        for s, h in old.items():
            signal.signal(s, h)
    return status


def split_own_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """``(own arguments, ROS arguments)``: the script's options before ``--ros-args``, and the rest."""
    a = list(argv)
    if "--ros-args" in a:
        i = a.index("--ros-args")
        return a[:i], a[i:]
    return a, []


def node_main(
    prog: str,
    doc: str | None,
    build: Callable[[], Sequence[Any]],
    argv: Sequence[str] | None = None,
    errors: tuple[type[BaseException], ...] = (),
) -> int:
    """Run a node script that takes only ROS arguments: ``prog [-h] [--ros-args ...]``.

    Parameters
    ----------
    prog : str
        Script name, used in messages and as ``argv[0]`` for rclpy.
    doc : str or None
        What ``-h``/``--help`` prints (the script module's docstring).
    build : callable
        Returns the nodes to spin (see :func:`run_nodes`); called only when the arguments are valid.
    argv : sequence of str, optional
        The arguments after the script name (default ``sys.argv[1:]``).
    errors : tuple of exception types
        Raised while building: printed as ``prog: error: message``, exit 2 (see :func:`run_nodes`).

    Returns
    -------
    int
        0 after help, a signal or a shutdown; 1 when a callback raised; 2 for bad arguments.
    """
    args = [prog, *(sys.argv[1:] if argv is None else argv)]
    own, _ = split_own_args(args[1:])
    if own:
        if own[0] in ("-h", "--help"):
            print(doc)
            return 0
        print(f"{prog}: error: unexpected arguments {own}; give parameters after --ros-args", file=sys.stderr)
        return 2
    return run_nodes(prog, build, args, errors=errors)
