"""The policy contract: what a tracking policy needs from the simulation around it, as data.

A :class:`PolicyContract` names the observation builder, its history (length, order, fill), the control
rate and physics timestep, the actuation (per-joint Kp, Kd, torque limit, armature where the policy
needs its own, default pose, action scale and clip), the robot model (name and SHA-256 of its *source*
XML file, e.g. ``g1_mjlab.xml``: the with-hands scene built on it shares the hash) and the reference
quantities the observation reads. It is written beside every exported policy (the ``contract`` key of
the ``.json``, :mod:`teleopit_agents.export`), derived for exports older than it
(:func:`contract_from_export_meta`: the paper's contract), and built in for released external trackers
(:data:`teleopit_envs.tracking.twist2_contract.TWIST2_G1_MJLAB`).

The env, the benchmark and the live runtime are built from a contract (:func:`cfg_from_contract`) and
check what they actually run against it (:func:`check_setup`), refusing a mismatch with a
:class:`ContractMismatchError` that names the field.

Actuation kinds:

* ``position_actuator``: MuJoCo position actuators (the paper's / mjlab's PD, force-limited), targets
  ``q* = q_default + scale * clip(a, -c, c)`` written to ``ctrl`` once per control step;
* ``torque_pd``: motor actuators (gear 1); every physics step
  ``tau = clip(Kp (q* - q) - Kd qdot, -tau_max, tau_max)`` is written to ``ctrl`` (TWIST2's deploy loop).
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from teleopit_envs.errors import TeleopitEnvsError
from teleopit_envs.paths import require_data
from teleopit_envs.robots import g1_constants as g1
from teleopit_envs.robots.g1_model import g1_xml_path
from teleopit_envs.tracking.config import G1TrackCfg
from teleopit_envs.tracking.observations import POLICY_DIM

CONTRACT_VERSION = 1
ActuationKind = Literal["position_actuator", "torque_pd"]
HistoryOrder = Literal["oldest_first_with_current", "oldest_first_without_current"]
ACTUATION_KINDS = ("position_actuator", "torque_pd")
HISTORY_ORDERS = ("oldest_first_with_current", "oldest_first_without_current")
#: Robot models a contract may name -> how to find the source XML (see :func:`robot_xml_path`).
ROBOT_MODELS = ("g1_mjlab", "twist2_g1_sim2sim_29dof")
TWIST2_XML = "policies/twist2/model/g1_sim2sim_29dof.xml"
_REL_TOL = 1e-9


class ContractMismatchError(TeleopitEnvsError, ValueError):
    """A policy contract and the setup that would run it disagree (or a contract is malformed)."""

    def __init__(self, field: str, expected: Any, got: Any, where: str = ""):
        self.field, self.expected, self.got = field, expected, got
        at = f" ({where})" if where else ""
        super().__init__(
            f"policy contract field {field!r}: the policy expects {_short(expected)}, the setup provides {_short(got)}{at}"
        )


def _short(value: Any) -> str:
    if isinstance(value, tuple | list | np.ndarray) and len(value) > 4:
        return f"[{', '.join(f'{float(v):g}' for v in list(value)[:4])}, ... ({len(value)} values)]"
    return repr(value)


def _floats(values: Any, n: int, field: str) -> tuple[float, ...]:
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    if arr.size != n:
        raise ContractMismatchError(field, f"{n} values", f"{arr.size} values", "malformed contract")
    if not np.all(np.isfinite(arr)):
        raise ContractMismatchError(field, "finite values", values, "malformed contract")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class Actuation:
    """How actions become joint torques (29 joints, :data:`~teleopit_envs.robots.g1_constants.JOINT_NAMES` order).

    ``armature=None``: the robot model's own (the paper's motor armature on ``g1_mjlab``, the XML's
    on TWIST2's model); a tuple overrides the model's joint armature.
    """

    kind: ActuationKind
    kp: tuple[float, ...]
    kd: tuple[float, ...]
    torque_limit: tuple[float, ...]
    default_joint_pos: tuple[float, ...]
    action_scale: tuple[float, ...]
    action_clip: float
    armature: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.kind not in ACTUATION_KINDS:
            raise ContractMismatchError("actuation.kind", ACTUATION_KINDS, self.kind, "malformed contract")
        n = g1.NUM_JOINTS
        for name in ("kp", "kd", "torque_limit", "default_joint_pos", "action_scale"):
            object.__setattr__(self, name, _floats(getattr(self, name), n, f"actuation.{name}"))
        if self.armature is not None:
            object.__setattr__(self, "armature", _floats(self.armature, n, "actuation.armature"))
        if not self.action_clip > 0:
            raise ContractMismatchError("actuation.action_clip", "> 0", self.action_clip, "malformed contract")

    def target(self, action: np.ndarray) -> np.ndarray:
        """PD targets q* = q_default + scale * clip(a, -c, c) (broadcasts over leading axes)."""
        return np.asarray(self.default_joint_pos) + np.asarray(self.action_scale) * np.clip(
            action, -self.action_clip, self.action_clip
        )


@dataclass(frozen=True)
class RobotModel:
    """The robot the policy runs on: a model name (:data:`ROBOT_MODELS`) and the SHA-256 of its source XML."""

    name: str
    xml_sha256: str

    def __post_init__(self) -> None:
        if self.name not in ROBOT_MODELS:
            raise ContractMismatchError("robot.name", ROBOT_MODELS, self.name, "malformed contract")


@dataclass(frozen=True)
class PolicyContract:
    """Everything a tracking policy assumes about its simulation (module docstring).

    Attributes:
        observation: the observation builder: ``"teleopit_g1track"`` (the paper's 167 + history,
            :mod:`teleopit_envs.tracking.observations`) or ``"twist2"`` (:mod:`teleopit_envs.tracking.twist2`).
        obs_dim: width of one network input row.
        history_length: frames of history.
        history_order: ``oldest_first_with_current`` (ours: the newest row is this step's frame) or
            ``oldest_first_without_current`` (TWIST2: the 10 steps before this one).
        history_fill: what the history holds at the first step (``"first_frame"``: copies of it).
        control_dt: policy period (s).
        physics_dt: physics timestep (s).
        actuation: :class:`Actuation`.
        robot: :class:`RobotModel`.
        reference_quantities: the reference quantities the observation reads.
        reference_time_offsets_steps: control steps ahead of "now" each reference frame is read at
            (ours ``(0,)``; TWIST2 ``(1, 0)``: its current mimic frame one step ahead, its "future" frame now).
        name: a label (``"g1track"``, ``"twist2"``).
    """

    observation: str
    obs_dim: int
    history_length: int
    history_order: HistoryOrder
    control_dt: float
    physics_dt: float
    actuation: Actuation
    robot: RobotModel
    reference_quantities: tuple[str, ...]
    reference_time_offsets_steps: tuple[int, ...] = (0,)
    history_fill: str = "first_frame"
    name: str = ""
    version: int = CONTRACT_VERSION

    def __post_init__(self) -> None:
        if self.observation not in OBSERVATION_BUILDERS:
            raise ContractMismatchError("observation", tuple(OBSERVATION_BUILDERS), self.observation, "malformed contract")
        if self.history_order not in HISTORY_ORDERS:
            raise ContractMismatchError("history_order", HISTORY_ORDERS, self.history_order, "malformed contract")
        if self.history_length < 0:
            raise ContractMismatchError("history_length", ">= 0", self.history_length, "malformed contract")
        if not (self.physics_dt > 0 and self.control_dt > 0):
            raise ContractMismatchError(
                "control_dt", "> 0 (and physics_dt > 0)", (self.control_dt, self.physics_dt), "malformed contract"
            )
        ratio = self.control_dt / self.physics_dt
        if abs(ratio - round(ratio)) > 1e-6:
            raise ContractMismatchError(
                "control_dt", f"a multiple of physics_dt {self.physics_dt}", self.control_dt, "malformed contract"
            )
        if self.version != CONTRACT_VERSION:
            raise ContractMismatchError("version", CONTRACT_VERSION, self.version, "contract written by another version")
        object.__setattr__(self, "reference_quantities", tuple(self.reference_quantities))
        object.__setattr__(self, "reference_time_offsets_steps", tuple(int(k) for k in self.reference_time_offsets_steps))

    @property
    def decimation(self) -> int:
        return int(round(self.control_dt / self.physics_dt))

    @property
    def control_hz(self) -> float:
        return 1.0 / self.control_dt

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        return d

    @staticmethod
    def from_dict(d: dict[str, Any], where: str = "") -> PolicyContract:
        """Inverse of :meth:`to_dict`; unknown or missing keys raise naming them (and ``where``, e.g. the file)."""
        try:
            fields = {f.name for f in dataclasses.fields(PolicyContract)}
            unknown = set(d) - fields
            if unknown:
                raise ContractMismatchError(min(unknown), f"one of {sorted(fields)}", "an unknown key", where)
            act = dict(d["actuation"])
            act_fields = {f.name for f in dataclasses.fields(Actuation)}
            if set(act) - act_fields:
                raise ContractMismatchError(
                    f"actuation.{min(set(act) - act_fields)}", f"one of {sorted(act_fields)}", "an unknown key", where
                )
            return PolicyContract(
                **{
                    **d,
                    "actuation": Actuation(**act),
                    "robot": RobotModel(**d["robot"]),
                    "reference_quantities": tuple(d["reference_quantities"]),
                    "reference_time_offsets_steps": tuple(d.get("reference_time_offsets_steps", (0,))),
                }
            )
        except KeyError as exc:
            raise ContractMismatchError(str(exc.args[0]), "present", "missing", where or "contract") from None
        except TypeError as exc:
            raise ContractMismatchError("contract", "the PolicyContract fields", str(exc), where) from None


#: Observation builder name -> (one row's width, what it is).
OBSERVATION_BUILDERS = {
    "teleopit_g1track": "teleopit_envs.tracking.observations.policy_observation (167) + 10 x 167 history",
    "twist2": "teleopit_envs.tracking.twist2.Twist2Observation (1432)",
}


# ----------------------------------------------------------------------------- robot models
def robot_xml_path(name: str) -> Path:
    """Source XML of a contract's robot model (``g1_mjlab``: menagerie's; TWIST2's: under the data root)."""
    if name == "g1_mjlab":
        return g1_xml_path()
    if name == "twist2_g1_sim2sim_29dof":
        return require_data(TWIST2_XML)
    raise ContractMismatchError("robot.name", ROBOT_MODELS, name)


def file_sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def robot_xml_sha256(name: str) -> str:
    """SHA-256 of the robot model's source XML file as it is on this machine."""
    return file_sha256(robot_xml_path(name))


# ----------------------------------------------------------------------------- ours
PAPER_REFERENCE_QUANTITIES = ("joint_pos", "joint_vel", "anchor_pos_w.z", "anchor_quat_w", "anchor_lin_vel_w", "anchor_ang_vel_w")


def paper_actuation() -> Actuation:
    """The paper's actuation (mjlab position PD from the motor armature, :mod:`g1_constants`)."""
    return Actuation(
        kind="position_actuator",
        kp=g1.kp_array(),
        kd=g1.kd_array(),
        torque_limit=g1.effort_limit_array(),
        default_joint_pos=g1.default_joint_pos(),
        action_scale=g1.action_scale_array(),
        action_clip=g1.ACTION_CLIP,
        armature=None,
    )


def paper_contract(xml_sha256: str | None = None, history_length: int = 10, name: str = "g1track") -> PolicyContract:
    """Our policies' contract: what ``Teleopit/G1Track-v0`` does (50 Hz policy, 200 Hz physics, 167 + 10 x 167).

    Args:
        xml_sha256: hash of the ``g1_mjlab.xml`` trained on (default: the one here).
        history_length: 10 (every export so far; a NoHistory policy gets its history and ignores it).
    """

    return PolicyContract(
        observation="teleopit_g1track",
        obs_dim=POLICY_DIM,
        history_length=history_length,
        history_order="oldest_first_with_current",
        control_dt=0.02,
        physics_dt=0.005,
        actuation=paper_actuation(),
        robot=RobotModel("g1_mjlab", xml_sha256 or robot_xml_sha256("g1_mjlab")),
        reference_quantities=PAPER_REFERENCE_QUANTITIES,
        reference_time_offsets_steps=(0,),
        name=name,
    )


def contract_from_export_meta(meta: dict[str, Any], where: str = "") -> PolicyContract:
    """The contract of one of our exports: its ``contract`` key, else (older exports) the paper's contract
    with the export's ``g1_xml_sha256``."""
    if "contract" in meta:
        return PolicyContract.from_dict(meta["contract"], where)
    return paper_contract(xml_sha256=meta.get("g1_xml_sha256") or None, name=Path(where).stem if where else "g1track")


# ----------------------------------------------------------------------------- building from a contract
#: Contract robot name -> G1TrackCfg.model values it may run on (the with-hands scene is built on g1_mjlab.xml).
CFG_MODELS = {"g1_mjlab": ("default", "with-hands"), "twist2_g1_sim2sim_29dof": ("twist2-xml",)}


def cfg_from_contract(contract: PolicyContract, base: Any = None, **overrides: Any):
    """A :class:`~teleopit_envs.tracking.config.G1TrackCfg` whose timing, history and actuation are the contract's.

    ``overrides`` (e.g. ``eval=True``, ``model="with-hands"``) are applied to ``base`` first; the contract's
    fields win and the result is checked with :func:`check_cfg`.
    """

    cfg = (base or G1TrackCfg()).replace(**overrides) if overrides else (base or G1TrackCfg())
    model = cfg.model if cfg.model in CFG_MODELS[contract.robot.name] else CFG_MODELS[contract.robot.name][0]
    actuation = None if _is_paper_actuation(contract.actuation) else contract.actuation
    cfg = cfg.replace(
        control_dt=contract.control_dt,
        physics_dt=contract.physics_dt,
        history_length=max(1, contract.history_length),
        action_clip=contract.actuation.action_clip,
        actuation=actuation,
        model=model,
    )
    check_cfg(contract, cfg)
    return cfg


def _is_paper_actuation(a: Actuation) -> bool:
    p = paper_actuation()
    return (
        a.kind == p.kind
        and all(
            np.allclose(getattr(a, f), getattr(p, f), rtol=_REL_TOL, atol=0.0)
            for f in ("kp", "kd", "torque_limit", "default_joint_pos", "action_scale")
        )
        and a.armature is None
    )


def check_cfg(contract: PolicyContract, cfg: Any, where: str = "tracking env") -> None:
    """Refuse a :class:`G1TrackCfg` that would run ``contract``'s policy differently (timing, history, actuation, model)."""
    if cfg.model not in CFG_MODELS[contract.robot.name]:
        raise ContractMismatchError("robot.name", contract.robot.name, f"G1TrackCfg.model={cfg.model!r}", where)
    actuation = cfg.actuation if cfg.actuation is not None else paper_actuation()
    check_setup(
        contract,
        where=where,
        control_dt=cfg.control_dt,
        physics_dt=cfg.physics_dt,
        history_length=cfg.history_length if contract.history_length else 0,
        actuation=actuation,
        robot_xml_sha256=robot_xml_sha256(contract.robot.name),
    )


def check_setup(
    contract: PolicyContract,
    where: str = "",
    *,
    observation: str | None = None,
    obs_dim: int | None = None,
    history_length: int | None = None,
    history_order: str | None = None,
    control_dt: float | None = None,
    physics_dt: float | None = None,
    actuation: Actuation | None = None,
    robot_xml_sha256: str | None = None,
    reference_quantities: tuple[str, ...] | None = None,
) -> None:
    """Compare what a consumer provides (``None`` = not checked) with the contract.

    Raises:
        ContractMismatchError: naming the first field that differs.
    """
    exact = {"observation": observation, "obs_dim": obs_dim, "history_length": history_length, "history_order": history_order}
    for field, got in exact.items():
        if got is not None and got != getattr(contract, field):
            raise ContractMismatchError(field, getattr(contract, field), got, where)
    for field, got in {"control_dt": control_dt, "physics_dt": physics_dt}.items():
        if got is not None and not np.isclose(got, getattr(contract, field), rtol=1e-6, atol=0.0):
            raise ContractMismatchError(field, getattr(contract, field), got, where)
    if robot_xml_sha256 is not None and robot_xml_sha256 != contract.robot.xml_sha256:
        raise ContractMismatchError(
            "robot.xml_sha256",
            contract.robot.xml_sha256,
            robot_xml_sha256,
            f"{where}; {contract.robot.name} source XML: {_xml_where(contract.robot.name)}",
        )
    if reference_quantities is not None:
        missing = [q for q in contract.reference_quantities if q not in reference_quantities]
        if missing:
            raise ContractMismatchError("reference_quantities", contract.reference_quantities, tuple(reference_quantities), where)
    if actuation is not None:
        mine = contract.actuation
        if actuation.kind != mine.kind:
            raise ContractMismatchError("actuation.kind", mine.kind, actuation.kind, where)
        for f in ("kp", "kd", "torque_limit", "default_joint_pos", "action_scale", "armature"):
            a, b = getattr(mine, f), getattr(actuation, f)
            if (a is None) != (b is None) or (a is not None and not np.allclose(a, b, rtol=_REL_TOL, atol=1e-12)):
                raise ContractMismatchError(f"actuation.{f}", a, b, where)
        if not np.isclose(actuation.action_clip, mine.action_clip):
            raise ContractMismatchError("actuation.action_clip", mine.action_clip, actuation.action_clip, where)


def _xml_where(name: str) -> str:
    try:
        return str(robot_xml_path(name))
    except Exception as exc:  # noqa: BLE001 - only for the message
        return f"not found ({exc})"
