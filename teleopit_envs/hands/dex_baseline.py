"""Baselines: dex-retargeting's vector and DexPilot optimisers on our hand models.

dex-retargeting (``pip install 'teleopit[dex]'``) is URDF-based: it builds a pinocchio model
and minimises, with NLopt's SLSQP, a Huber loss on robot vectors ``x_task - x_origin`` against
scaled human vectors (vector: wrist -> fingertips; DexPilot: fingertip pairs and wrist ->
fingertips, with its pinch projection), plus ``norm_delta ||q - q_prev||²``. This adapter feeds
it the same input and scores it on the same hand as ``ours`` and ``mink``:

* **Model.** The hand's own URDF (the config's model file, or the one URDF next to an MJCF) is
  copied with visuals/collisions stripped, ``continuous`` joints written as ``revolute`` with
  the MuJoCo model's range, and one fixed link ``kp_<name>`` per keypoint placed where our
  ``kp_<name>`` site is (offsets computed through a rigid fit of the two models' common body
  origins, so MJCF-vs-URDF frame differences are absorbed). Hands without a URDF (menagerie
  MJCF) raise :class:`~teleopit_envs.hands.methods.MethodUnavailable`.
* **Config.** The package's own teleop config where it ships one for that hand
  (:data:`SHIPPED`, names translated to our URDF), else one built from our hand config:
  origin ``kp_wrist``, tasks the present fingertips ``kp_<finger>_tip``, human indices wrist
  and MediaPipe tips, ``scaling_factor = L_R / L_H_REF``. Its output low-pass filter is off
  unless ``output_ema`` is given (the bench runs every method unfiltered).
* **Couplings.** ``target_joint_names`` are our independent joints. URDF mimic tags identical
  to our coupling map go through dex-retargeting's own mimic adaptor; other couplings (a
  config's polynomial table) through :class:`CouplingAdaptor`, built on our
  :class:`~teleopit_envs.hands.coupling.CouplingMap`.
* **Input.** Our wrist-frame human keypoints ``h`` (metres, MediaPipe 21) -> human vectors
  ``v = h_task - h_origin`` in the robot's canonical frame (our convention: identity) ->
  pinocchio's root frame ``v_pin = R_pm R_c v`` (``R_c`` the canonical frame in MuJoCo world,
  ``R_pm`` MuJoCo world -> pinocchio world). This replaces dex-retargeting's MANO operator
  frame, whose alignment with a URDF's base is only guaranteed for the package's own URDFs.
* **Output.** pinocchio ``q`` (all dofs, mimic joints filled) -> MuJoCo qpos by joint name
  -> independent ``q`` (clipped to the limits) as :class:`RetargetResult`, like mink.
"""

from __future__ import annotations

import math
import shutil
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from teleopit_envs.errors import TeleopitEnvsError
from teleopit_envs.hands.keypoints import FINGERS, TIP_INDEX
from teleopit_envs.hands.kinematics import HandKinematics
from teleopit_envs.hands.model import HandModel, load_hand, mimic_couplings_from_urdf
from teleopit_envs.hands.retargeter import RetargetResult

L_H_REF = 0.095
"""Nominal human wrist -> middle-MCP length (m) for built configs' ``scaling_factor``
(the shared recording's median is 0.0966 m)."""

KINDS = ("vector", "dexpilot")


class DexUnavailable(TeleopitEnvsError, RuntimeError):
    """dex-retargeting cannot run this hand (no URDF, missing package, unsupported joints)."""


@dataclass(frozen=True)
class ShippedConfig:
    """A dex-retargeting teleop config shipped in the package, mapped onto our URDF.

    Attributes:
        stem: config file stem in ``dex_retargeting/configs/teleop`` (``_dexpilot`` appended
            for DexPilot).
        joint_prefix: prefix our URDF adds to the package URDF's joint names.
        links: package link name -> our URDF link (or ``kp_<keypoint>`` link).
        note: how the mapping was made (docs).
    """

    stem: str
    joint_prefix: str
    links: dict[str, str]
    note: str = ""


SHIPPED: dict[str, ShippedConfig] = {
    "inspire_dfq_right": ShippedConfig(
        stem="inspire_hand_right",
        joint_prefix="R_",
        links={
            "base": "R_hand_base_link",
            "thumb_tip": "kp_thumb_tip",
            "index_tip": "kp_index_tip",
            "middle_tip": "kp_middle_tip",
            "ring_tip": "kp_ring_tip",
            "pinky_tip": "kp_little_tip",
        },
        note="same Inspire hand (joint names with an R_ prefix); base -> R_hand_base_link, tips -> our tip points",
    ),
}


def _require_dex() -> None:
    try:
        import dex_retargeting  # noqa: F401
        import pinocchio  # noqa: F401
    except ImportError as err:
        raise DexUnavailable(
            f"dex-retargeting is not installed ({err}); pip install 'teleopit[dex]' "
            "(dex-retargeting, pin, six; torch from the base install)"
        ) from err


def find_urdf(hand: HandModel) -> Path:
    """The URDF dex-retargeting loads for a hand: its model file, or the one URDF beside it.

    Raises:
        DexUnavailable: no URDF (e.g. a menagerie MJCF), or several candidates.
    """
    if hand.path.suffix.lower() == ".urdf":
        return hand.path
    cands = sorted(hand.path.parent.glob("*.urdf"))
    if not cands or hand.config.root_body is not None:
        what = f"subtree {hand.config.root_body!r} of an MJCF" if hand.config.root_body else "MJCF"
        raise DexUnavailable(
            f"{hand.name}: model {hand.path} is {what} with no URDF of that hand beside it; "
            "dex-retargeting loads URDF only (pinocchio)"
        )
    if len(cands) > 1:
        raise DexUnavailable(f"{hand.name}: several URDFs beside {hand.path}: {[c.name for c in cands]}")
    return cands[0]


def _fit_rigid(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``R, t`` minimising ``Σ ||R src_i + t - dst_i||²`` (Kabsch)."""
    cs, cd = src.mean(0), dst.mean(0)
    u, _, vt = np.linalg.svd((src - cs).T @ (dst - cd))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return rot, cd - rot @ cs


@dataclass(frozen=True)
class DexModel:
    """Our hand expressed for dex-retargeting.

    Attributes:
        urdf: the augmented URDF written for dex-retargeting.
        source_urdf: the hand's URDF it was made from.
        joint_names: pinocchio dof joint names, in pinocchio order.
        mj_qpos: ``(nq_pin,)`` MuJoCo qpos address of each pinocchio joint.
        rot_pm, pos_pm: MuJoCo world -> pinocchio world (``x_p = R x_m + t``).
        kp_links: keypoint name -> ``kp_<name>`` link added to the URDF.
    """

    urdf: Path
    source_urdf: Path
    joint_names: tuple[str, ...]
    mj_qpos: np.ndarray
    rot_pm: np.ndarray
    pos_pm: np.ndarray
    kp_links: dict[str, str] = field(default_factory=dict)


def _pin_model(urdf: Path):  # type: ignore[no-untyped-def]
    import pinocchio as pin

    return pin.buildModelFromUrdf(str(urdf))


def build_dex_model(hand: HandModel, kin: HandKinematics, out_dir: Path) -> DexModel:
    """Write the augmented URDF (see the module docstring) and the joint / frame maps.

    Raises:
        DexUnavailable: no URDF, or its joints differ from our MuJoCo model's.
    """
    import pinocchio as pin

    src = find_urdf(hand)
    root = ET.parse(src).getroot()
    m = hand.model
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    for joint in root.iter("joint"):
        if joint.get("type") == "continuous":
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint.get("name", ""))
            lo, hi = m.jnt_range[jid] if jid >= 0 and m.jnt_limited[jid] else (-math.pi, math.pi)
            joint.set("type", "revolute")
            for el in joint.findall("limit"):
                joint.remove(el)
            ET.SubElement(joint, "limit", lower=repr(float(lo)), upper=repr(float(hi)), effort="0", velocity="0")
    # joint correspondence
    raw_path = out_dir / "raw.urdf"
    ET.ElementTree(root).write(raw_path)
    pm = _pin_model(raw_path)
    if pm.nq != pm.nv:
        raise DexUnavailable(f"{hand.name}: {src} has joints with nq != nv after conversion; dex-retargeting cannot handle them")
    names = tuple(n for i, n in enumerate(pm.names) if pm.nqs[i] > 0)
    mj_names = {m.joint(j).name for j in range(m.njnt)}
    if set(names) != mj_names:
        raise DexUnavailable(
            f"{hand.name}: joints of {src} differ from the MuJoCo model's: only in URDF "
            f"{sorted(set(names) - mj_names)}, only in MuJoCo {sorted(mj_names - set(names))}"
        )
    mj_qpos = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in names], dtype=int)
    # rigid map MuJoCo world -> pinocchio world from the common body origins at the rest pose
    cpl = kin.coupling
    qbar0 = cpl.expand(np.clip(np.zeros(cpl.n), cpl.lower, cpl.upper))
    data = mujoco.MjData(m)
    data.qpos[:] = qbar0
    mujoco.mj_kinematics(m, data)
    pd = pm.createData()
    pin.framesForwardKinematics(pm, pd, qbar0[mj_qpos])
    src_pts, dst_pts = [], []
    for b in range(1, m.nbody):
        name = m.body(b).name
        if name and pm.existFrame(name, pin.BODY):
            src_pts.append(data.xpos[b].copy())
            dst_pts.append(pd.oMf[pm.getFrameId(name, pin.BODY)].translation.copy())
    if len(src_pts) < 3:
        raise DexUnavailable(f"{hand.name}: fewer than 3 bodies shared between {hand.path.name} and {src.name}")
    rot_pm, pos_pm = _fit_rigid(np.array(src_pts), np.array(dst_pts))
    # one fixed kp_<name> link per keypoint, at our site
    links = {l.get("name") for l in root.iter("link")}
    kp_links = {}
    for key, sid in hand.site_ids.items():
        body = hand.config.points[key].body
        if body not in links:
            raise DexUnavailable(f"{hand.name}: keypoint {key!r} sits on body {body!r}, not a link of {src}")
        x_pin = rot_pm @ data.site_xpos[sid] + pos_pm
        off = pd.oMf[pm.getFrameId(body, pin.BODY)].actInv(x_pin)
        name = f"kp_{key}"
        ET.SubElement(root, "link", name=name)
        joint = ET.SubElement(root, "joint", name=f"{name}_fixed", type="fixed")
        ET.SubElement(joint, "origin", xyz=" ".join(repr(float(c)) for c in off), rpy="0 0 0")
        ET.SubElement(joint, "parent", link=body)
        ET.SubElement(joint, "child", link=name)
        kp_links[key] = name
    urdf = out_dir / src.name
    ET.ElementTree(root).write(urdf)
    return DexModel(urdf, src, names, mj_qpos, rot_pm, pos_pm, kp_links)


def _present_fingers(hand: HandModel) -> list[str]:
    return [f for f in FINGERS if f"{f}_tip" in hand.site_ids]


def dex_config(hand: HandModel, kin: HandKinematics, dm: DexModel, kind: str) -> tuple[dict[str, Any], str]:
    """dex-retargeting config dict for ``kind`` (``"vector"`` / ``"dexpilot"``) and its origin.

    Returns:
        ``(config, source)``: the ``retargeting`` mapping and ``"shipped:<file>"`` or ``"built"``.
    """
    if kind not in KINDS:
        raise ValueError(f"dex kind must be one of {KINDS}, got {kind!r}")
    cpl = kin.coupling
    shipped = SHIPPED.get(hand.name)
    if shipped is not None:
        import dex_retargeting
        import yaml

        stem = shipped.stem + ("_dexpilot" if kind == "dexpilot" else "")
        path = Path(dex_retargeting.__file__).parent / "configs" / "teleop" / f"{stem}.yml"
        cfg = dict(yaml.safe_load(path.read_text())["retargeting"])
        for key in ("target_origin_link_names", "target_task_link_names", "finger_tip_link_names"):
            if key in cfg:
                cfg[key] = [shipped.links[n] for n in cfg[key]]
        if "wrist_link_name" in cfg:
            cfg["wrist_link_name"] = shipped.links[cfg["wrist_link_name"]]
        joints = [shipped.joint_prefix + n for n in cfg.get("target_joint_names", [])]
        if joints and set(joints) != set(cpl.names):
            raise DexUnavailable(f"{hand.name}: {path.name} target joints {joints} != our active joints {list(cpl.names)}")
        source = f"shipped:{path.name}"
    else:
        fingers = _present_fingers(hand)
        lr = float(np.linalg.norm(kin.points(np.clip(np.zeros(cpl.n), cpl.lower, cpl.upper))[9]))
        tips = [dm.kp_links[f"{f}_tip"] for f in fingers]
        cfg = {"type": "vector" if kind == "vector" else "DexPilot", "scaling_factor": lr / L_H_REF}
        if kind == "vector":
            cfg.update(target_origin_link_names=[dm.kp_links["wrist"]] * len(tips), target_task_link_names=tips,
                       target_link_human_indices=[[0] * len(tips), [TIP_INDEX[f] for f in fingers]])  # fmt: skip
        else:
            cfg.update(wrist_link_name=dm.kp_links["wrist"], finger_tip_link_names=tips)
            if fingers != list(FINGERS[: len(fingers)]):  # the default human indices assume thumb, index, ... in order
                from dex_retargeting.optimizer import DexPilotOptimizer

                o, t = DexPilotOptimizer.generate_link_indices(len(fingers))
                hidx = [0] + [TIP_INDEX[f] for f in fingers]
                cfg["target_link_human_indices"] = [[hidx[i] for i in o], [hidx[i] for i in t]]
        source = "built"
    cfg["urdf_path"] = str(dm.urdf)
    cfg["target_joint_names"] = list(cpl.names)
    cfg["low_pass_alpha"] = -1.0  # off; the adapter applies output_ema itself if asked
    return cfg, source


class CouplingAdaptor:
    """dex-retargeting kinematic adaptor from our :class:`CouplingMap` (any polynomial couplings).

    ``forward_qpos``: pinocchio ``q`` with the target (independent) joints set -> all joints
    ``φ(q)``; ``backward_jacobian``: ``J_pin -> J_pin P ∂φ/∂q`` at the last forward point
    (``P`` reorders pinocchio columns to MuJoCo qpos order).
    """

    def __init__(self, robot: Any, target_joint_names: list[str], dm: DexModel, kin: HandKinematics) -> None:
        self.robot = robot
        self.target_joint_names = target_joint_names
        self.idx_pin2target = np.array([robot.get_joint_index(n) for n in target_joint_names])
        self.cpl = kin.coupling
        pin_names = list(robot.dof_joint_names)
        self._mj = np.array([dm.mj_qpos[dm.joint_names.index(n)] for n in pin_names])
        passive = set(self.cpl.passive.tolist())
        self.idx_pin2mimic = np.array([i for i, a in enumerate(self._mj) if a in passive], dtype=int)
        self._q = np.zeros(self.cpl.n)

    def forward_qpos(self, pin_qpos: np.ndarray) -> np.ndarray:
        """All joints from the independent ones (pinocchio order, in place)."""
        self._q = np.asarray(pin_qpos, dtype=float)[self.idx_pin2target].copy()
        pin_qpos[:] = self.cpl.expand(self._q)[self._mj]
        return pin_qpos

    def backward_jacobian(self, jacobian: np.ndarray) -> np.ndarray:
        """Chain rule through the couplings: ``(..., nq_pin) -> (..., n)``."""
        dphi = self.cpl.jacobian(self._q)[self._mj]  # (nq_pin, n)
        return jacobian @ dphi


class DexRetargeter:
    """dex-retargeting's vector or DexPilot optimiser on one of our hands (same interface as mink).

    Args:
        hand: a loaded hand or a configured hand name.
        kind: ``"vector"`` or ``"dexpilot"``.
        landmark_ema: input EMA weight (as :class:`SolverSettings`), or None.
        output_ema: weight of dex-retargeting's own output low-pass filter, or None (off).

    Raises:
        DexUnavailable: package missing, hand without URDF, joints that do not match.
    """

    def __init__(
        self, hand: HandModel | str, kind: str = "vector",
        landmark_ema: float | None = None, output_ema: float | None = None,
    ) -> None:  # fmt: skip
        _require_dex()
        from dex_retargeting.kinematics_adaptor import MimicJointKinematicAdaptor
        from dex_retargeting.optimizer_utils import LPFilter
        from dex_retargeting.retargeting_config import RetargetingConfig

        self.hand = load_hand(hand) if isinstance(hand, str) else hand
        self.kin = HandKinematics(self.hand)
        self.kind = kind
        self.landmark_ema = landmark_ema
        self._tmp = Path(tempfile.mkdtemp(prefix="teleopit-dex-"))
        try:
            self.dm = build_dex_model(self.hand, self.kin, self._tmp)
            cfg, self.config_source = dex_config(self.hand, self.kin, self.dm, kind)
            self.config = cfg
            cpl = self.kin.coupling
            mimic = {c.joint: (c.source, c.poly) for c in mimic_couplings_from_urdf(self.dm.source_urdf)}
            ours = {self.hand.model.joint(int(np.where(self.hand.model.jnt_qposadr == a)[0][0])).name:
                    (cpl.names[s], tuple(p)) for a, s, p in zip(cpl.passive, cpl.source, cpl.poly)}  # fmt: skip
            same = set(mimic) == set(ours) and all(
                ours[j][0] == src and np.allclose(ours[j][1], (*poly, 0, 0, 0, 0, 0)[:5]) for j, (src, poly) in mimic.items()
            )
            rc = RetargetingConfig.from_dict(dict(cfg), override={"ignore_mimic_joint": not same})
            saved, tempfile.tempdir = tempfile.tempdir, str(self._tmp)  # build() leaves a mkdtemp copy behind
            try:
                self.seq = rc.build()
            finally:
                tempfile.tempdir = saved
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)
        opt = self.seq.optimizer
        if same and len(mimic):
            assert isinstance(opt.adaptor, MimicJointKinematicAdaptor)
            self.coupling_route = "dex-retargeting mimic adaptor (URDF mimic tags)"
        elif len(cpl.passive):
            adaptor = CouplingAdaptor(opt.robot, list(opt.target_joint_names), self.dm, self.kin)
            opt.set_kinematic_adaptor(adaptor)  # type: ignore[arg-type]
            opt.idx_pin2fixed = np.array([i for i in opt.idx_pin2fixed if i not in set(adaptor.idx_pin2mimic)], dtype=int)
            self.coupling_route = "teleopit CouplingAdaptor (config couplings)"
        else:
            self.coupling_route = "none (no couplings)"
        if list(opt.robot.dof_joint_names) != list(self.dm.joint_names):
            raise DexUnavailable(f"{self.hand.name}: dex-retargeting's joint order differs from the URDF's")
        self._filter = LPFilter(output_ema) if output_ema is not None else None
        idx = opt.target_link_human_indices
        self._origin, self._task = np.asarray(idx[0], dtype=int), np.asarray(idx[1], dtype=int)
        self._m = self.dm.rot_pm @ self.kin.rot_c  # canonical -> pinocchio world
        self._fixed = np.zeros(len(opt.idx_pin2fixed), dtype=np.float32)
        self.reset()

    @property
    def n(self) -> int:
        """Number of independent joints."""
        return self.kin.n

    def pin_to_mj(self, pin_q: np.ndarray) -> np.ndarray:
        """pinocchio configuration -> MuJoCo qpos (joints by name; others at ``qpos0``)."""
        qbar = self.kin.coupling.qpos0.copy()
        qbar[self.dm.mj_qpos] = pin_q
        return qbar

    def mj_to_pin(self, qbar: np.ndarray) -> np.ndarray:
        """MuJoCo qpos -> pinocchio configuration."""
        return np.asarray(qbar, dtype=float)[self.dm.mj_qpos].copy()

    def reset(self, q0: np.ndarray | None = None) -> None:
        """dex-retargeting's own reset (warm start at mid-range), or warm start at ``q0``."""
        self.seq.reset()
        if q0 is not None:
            self.seq.last_qpos = np.asarray(q0, dtype=np.float32).copy()
        if hasattr(self.seq.optimizer, "projected"):
            self.seq.optimizer.projected[:] = False
        if self._filter is not None:
            self._filter.reset()
        self._kp_filt: np.ndarray | None = None

    def ref_value(self, kp_wrist: np.ndarray) -> np.ndarray:
        """Human vectors ``h_task - h_origin`` in pinocchio's world frame, ``(V, 3)``."""
        h = np.asarray(kp_wrist, dtype=float)
        return (h[self._task] - h[self._origin]) @ self._m.T

    def retarget(self, kp_wrist: np.ndarray) -> RetargetResult:
        """One frame from wrist-frame human keypoints ``(21, 3)`` (metres)."""
        kp = np.asarray(kp_wrist, dtype=float)
        if self.landmark_ema is not None and self._kp_filt is not None:
            kp = self.landmark_ema * kp + (1.0 - self.landmark_ema) * self._kp_filt
        self._kp_filt = kp
        ref = self.ref_value(kp)
        t0 = time.perf_counter()
        pin_q = self.seq.retarget(ref, fixed_qpos=self._fixed)
        solve_s = time.perf_counter() - t0
        if self._filter is not None:
            pin_q = self._filter.next(pin_q)
        self.last_pin_q = np.asarray(pin_q, dtype=float)
        cpl = self.kin.coupling
        q = np.clip(cpl.reduce(self.pin_to_mj(pin_q)), cpl.lower, cpl.upper)
        return RetargetResult(q=q, qbar=cpl.expand(q), solve_s=solve_s, nit=int(self.seq.optimizer.opt.get_numevals()),
                              value=float(self.seq.optimizer.opt.last_optimum_value()))  # fmt: skip


__all__ = ["KINDS", "L_H_REF", "SHIPPED", "CouplingAdaptor", "DexRetargeter", "DexUnavailable", "build_dex_model",
           "dex_config", "find_urdf"]  # fmt: skip
