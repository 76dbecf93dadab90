"""One 50 Hz decision of the live tracking policy, built from its contract: observation, history, action, PD targets.

* :class:`PaperPolicyStep` (``observation = "teleopit_g1track"``, our policies): the 167-float observation
  (:func:`teleopit_envs.tracking.observations.policy_observation`) and a history of the last
  ``history_length`` of them, newest last, this step's included, first filled with the first frame;
  targets ``q_default + scale * clip(a, -c, c)``.
* :class:`Twist2PolicyStep` (``observation = "twist2"``): TWIST2's 1432 floats
  (:class:`teleopit_envs.tracking.twist2.Twist2Observation`). Live there is no reference a step ahead:
  both mimic slots get the newest processed reference, as TWIST2's own deploy servers do (FACTS.md §1.3,
  measured there: the same joint error as the training offsets).

Both read the reference the :class:`~teleopit_teleop.reference_processor.ReferenceProcessor` supplies
(a batch-1 :class:`~teleopit_envs.tracking.state.ReferenceFrame`: pelvis and torso poses and velocities,
joints), so the processor serves any contract whose ``reference_quantities`` it holds.
"""

from __future__ import annotations

import numpy as np

from teleopit_envs.tracking.contract import PolicyContract, paper_contract
from teleopit_envs.tracking.observations import policy_observation
from teleopit_envs.tracking.state import ReferenceFrame, RobotState
from teleopit_envs.tracking.twist2 import Twist2Observation
from teleopit_envs.tracking.wrappers import push_history

#: What the reference processor's frames hold (every contract's reference quantities must be among them).
PROCESSOR_QUANTITIES = (
    "joint_pos",
    "joint_vel",
    "anchor_pos_w.z",
    "anchor_quat_w",
    "anchor_lin_vel_w",
    "anchor_ang_vel_w",
    "root_pos_w.z",
    "root_quat_w",
    "root_lin_vel_w",
    "root_ang_vel_w",
)


class PaperPolicyStep:
    """Our policies (module docstring)."""

    def __init__(self, policy, contract: PolicyContract) -> None:
        self.policy, self.contract = policy, contract
        self.default_q = np.asarray(contract.actuation.default_joint_pos)
        self.use_history = bool(getattr(policy, "use_history", True))
        self.history: np.ndarray | None = None

    def reset(self) -> None:
        self.history = None

    def __call__(self, robot: RobotState, ref: ReferenceFrame, last_action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(raw action (29,), PD targets (29,))."""
        obs = policy_observation(robot, ref)
        if self.history is None:
            self.history = np.repeat(obs[:, None], self.contract.history_length, axis=1)
        else:
            self.history = push_history(self.history, obs)
        action = np.asarray(self.policy(obs, self.history if self.use_history else None), dtype=np.float64).reshape(-1)
        return action, self.contract.actuation.target(action)


class Twist2PolicyStep:
    """TWIST2 (module docstring)."""

    def __init__(self, policy, contract: PolicyContract) -> None:
        self.policy, self.contract = policy, contract
        self.default_q = np.asarray(contract.actuation.default_joint_pos)
        self.obs = Twist2Observation(1, self.default_q, contract.history_length)

    def reset(self) -> None:
        self.obs.reset()

    def __call__(self, robot: RobotState, ref: ReferenceFrame, last_action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        obs = self.obs(robot, ref, ref, np.asarray(last_action, dtype=np.float64).reshape(1, -1))
        action = np.asarray(self.policy(obs), dtype=np.float64).reshape(-1)
        return action, self.contract.actuation.target(action)


def make_policy_step(policy) -> PaperPolicyStep | Twist2PolicyStep:
    """The step for ``policy``'s contract (``policy.contract``; without one: the paper's, e.g. test doubles)."""
    contract = getattr(policy, "contract", None) or paper_contract(xml_sha256="unchecked")
    if contract.observation == "twist2":
        return Twist2PolicyStep(policy, contract)
    return PaperPolicyStep(policy, contract)
