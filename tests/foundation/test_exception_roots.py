"""One exception root per package: every public exception class a package defines derives from its root
(``teleopit_envs.errors.TeleopitEnvsError``, ``teleopit_agents.errors.TeleopitAgentsError``,
``teleopit_teleop.errors.TeleopitTeleopError``), beside its built-in base.

Read from the source (ast), so no optional dependency is imported: a class is an exception class when a base
is named ``*Error``/``*Exception`` (built-in or the package's) or is another exception class of the package;
it complies when a base is the root or a complying class of the same package. There is no allow-list.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ROOTS = {"teleopit_envs": "TeleopitEnvsError", "teleopit_agents": "TeleopitAgentsError", "teleopit_teleop": "TeleopitTeleopError"}


def _base_name(node: ast.expr) -> str:
    return node.attr if isinstance(node, ast.Attribute) else node.id if isinstance(node, ast.Name) else ""


def _classes(package: str) -> dict[str, list[str]]:
    """``module:Class`` -> base names of every top-level class in ``package``."""
    out = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.ClassDef):
                out[f"{module}:{node.name}"] = [_base_name(b) for b in node.bases]
    return out


def exception_classes(package: str) -> dict[str, bool]:
    """``module:Class`` -> complies, for the public exception classes of ``package``."""
    classes = _classes(package)
    root = ROOTS[package]
    names = {key.split(":")[1] for key in classes}
    exc = {k for k, bases in classes.items() if any(b.endswith(("Error", "Exception")) for b in bases)}
    ok: set[str] = {k for k in classes if k.endswith(f":{root}")}
    for _ in range(len(classes)):  # to a fixed point: subclasses of exception classes, of complying ones
        exc_names = {k.split(":")[1] for k in exc}
        ok_names = {k.split(":")[1] for k in ok}
        exc |= {k for k, bases in classes.items() if set(bases) & exc_names}
        ok |= {k for k in exc if set(classes[k]) & (ok_names | {root})}
    assert root in names, f"{package} defines no {root}"
    return {k: k in ok for k in sorted(exc) if not k.split(":")[1].startswith("_") and not k.endswith(f":{root}")}


@pytest.mark.parametrize("package", sorted(ROOTS))
def test_every_exception_derives_from_its_package_root(package):
    found = exception_classes(package)
    assert found, package
    missing = sorted(k for k, ok in found.items() if not ok)
    assert not missing, f"exceptions of {package} not under {ROOTS[package]}: {missing}"


def test_the_roots_keep_the_builtin_bases():
    """``except ValueError`` (and the like) still catches what it caught."""
    import pickle

    from teleopit_envs.body.errors import BodyInputError
    from teleopit_envs.errors import TeleopitEnvsError
    from teleopit_envs.motion.safe_pickle import UnsafePickleError
    from teleopit_envs.overrides import OverrideError
    from teleopit_envs.paths import DataNotFoundError
    from teleopit_envs.tracking.contract import ContractMismatchError
    from teleopit_teleop.bridge.protocol import ProtocolError
    from teleopit_teleop.errors import TeleopitTeleopError
    from teleopit_teleop.robot.unitree import RobotBackendError

    assert issubclass(BodyInputError, ValueError) and issubclass(DataNotFoundError, FileNotFoundError)
    assert issubclass(UnsafePickleError, pickle.UnpicklingError) and issubclass(ContractMismatchError, ValueError)
    assert issubclass(OverrideError, TypeError) and issubclass(OverrideError, ValueError)
    assert all(issubclass(e, TeleopitEnvsError) for e in (BodyInputError, DataNotFoundError, UnsafePickleError, OverrideError))
    assert issubclass(ProtocolError, TeleopitTeleopError) and issubclass(ProtocolError, ValueError)
    assert issubclass(RobotBackendError, TeleopitTeleopError) and issubclass(RobotBackendError, RuntimeError)
    err = pickle.loads(pickle.dumps(DataNotFoundError("no data")))  # crosses processes as before
    assert type(err) is DataNotFoundError and str(err) == "no data"


#: module:Class -> the built-in base it had before its root was added (still a base).
MOVED = {
    "teleopit_envs.extras:MissingExtraError": ImportError,
    "teleopit_envs.hands.config:HandConfigError": ValueError,
    "teleopit_envs.hands.dex_baseline:DexUnavailable": RuntimeError,
    "teleopit_envs.hands.methods:MethodUnavailable": RuntimeError,
    "teleopit_envs.hands.recordings:RecordingError": ValueError,
    "teleopit_envs.hands.video:VideoError": ValueError,
    "teleopit_envs.xr.tracking:TrackingError": ValueError,
    "teleopit_agents.policy:PolicyFileError": ValueError,
    "teleopit_agents.resume:ResumeRefused": ValueError,
    "teleopit_agents.safe_load:UnsafePolicyFileError": ValueError,
    "teleopit_teleop.inputs.bvh:DatagramError": ValueError,
    "teleopit_teleop.inputs.xrobotoolkit:XRoboToolkitError": ValueError,
    "teleopit_teleop.lerobot_export:ExportError": ValueError,
    "teleopit_teleop.runtime.config:TeleopError": RuntimeError,
    "teleopit_teleop.runtime.heartbeat:ChildDied": RuntimeError,
    "teleopit_teleop.runtime.heartbeat:ChildStalled": RuntimeError,
    "teleopit_teleop.runtime.workers:WorkerKilled": RuntimeError,
    "teleopit_teleop.runtime.workers:WorkerStalled": RuntimeError,
    "teleopit_teleop.session:SessionError": ValueError,
    "teleopit_teleop.video.client:SignallingError": RuntimeError,
    "teleopit_teleop.video.hub:FrameError": ValueError,
    "teleopit_teleop.video.sender:OfferError": ValueError,
    "teleopit_teleop.video.worker:VideoUnavailable": ValueError,
    "teleopit_teleop.viewer.model:ViewerModelError": ValueError,
}


@pytest.mark.parametrize("name", sorted(MOVED))
def test_moved_classes_keep_their_builtin_base(name):
    import importlib

    module, cls_name = name.split(":")
    try:
        mod = importlib.import_module(module)
    except ImportError as exc:  # a module of an optional extra that is not installed here
        pytest.skip(f"{module}: {exc}")
    cls = getattr(mod, cls_name)
    root = importlib.import_module(f"{module.split('.')[0]}.errors")
    assert issubclass(cls, getattr(root, ROOTS[module.split(".")[0]])) and issubclass(cls, MOVED[name])
