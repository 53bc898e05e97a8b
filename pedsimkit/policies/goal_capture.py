"""Goal capture: near its goal, a discrete policy takes an action that reaches it.

Why: about half of the shipped PPO-PSD's time-outs on the random scenes are robots that came
within 0.5 m of their goal and never within the 0.2 m arrival tolerance: they pass the goal and
circle it at speed (docs/training.md, "Goal capture"). The expert they were cloned from does not
do this. Which of the 28 actions brings the robot's centre within the tolerance in the next
second is plain geometry on the target pose, so it is computed, not learned: of the actions that
reach the goal within ``horizon`` seconds, the policy's most probable one is taken. Where no
action reaches it, the policy's own choice stands. It reads the goal observation only (the
target pose in the robot frame), so it runs where the policy runs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.policies.lookahead import unicycle_arcs

__all__ = ["GoalCapture"]


class GoalCapture:
    """Which discrete actions, held from now, bring the robot's centre to its goal.

    Args:
        horizon: s, how long each action is held in the check.
        dt: s, the world's step: arrival is checked after every step, so the arcs are sampled there.
        tolerance: m, the world's arrival distance (``world.robot_goal_tolerance``).
        margin: m taken off ``tolerance``, so that a reaching action arrives with room to spare.
        actions: (A, 2) (v m/s, w rad/s) table; the paper's 28 by default.
    """

    def __init__(
        self,
        horizon: float,
        dt: float,
        tolerance: float,
        margin: float = 0.02,
        actions: NDArray[np.float64] = DISCRETE_ACTIONS,
    ) -> None:
        if horizon <= 0 or dt <= 0:
            raise ValueError(f"horizon and dt must be > 0, got {horizon} and {dt}")
        if not 0 <= margin < tolerance:
            raise ValueError(f"margin must lie in [0, tolerance {tolerance}), got {margin}")
        self.horizon, self.dt, self.reach = float(horizon), float(dt), float(tolerance - margin)
        steps = max(1, int(np.floor(horizon / dt + 1e-9)))
        times = dt * np.arange(1, steps + 1, dtype=np.float64)  # (K,) s: the world's step ends within the horizon
        # (A, K) the exact unicycle arcs from a robot at the origin heading along x: the robot frame
        arcs, _ = unicycle_arcs(np.zeros((1, 1, 2)), np.zeros((1, 1)), actions, times)
        self.arc_x, self.arc_y = arcs[0, 0, ..., 0], arcs[0, 0, ..., 1]
        # The farthest any action gets: goals beyond it need no arcs checked.
        self.max_reach = float(np.hypot(self.arc_x, self.arc_y).max(initial=0.0)) + self.reach

    def reaching(self, goal: NDArray[np.floating]) -> NDArray[np.bool_]:
        """(B, A) whether holding each action brings the robot within the reach of its goal.

        Args:
            goal: (B, >= 2) target poses in the robot frame, (x m ahead, y m to the left, ...).
        """
        x = np.asarray(goal[:, 0], dtype=np.float64)
        y = np.asarray(goal[:, 1], dtype=np.float64)
        out = np.zeros((len(x), self.arc_x.shape[0]), dtype=bool)
        near = np.nonzero(np.hypot(x, y) < self.max_reach)[0]
        if near.size:
            dx = self.arc_x[None] - x[near, None, None]  # (N, A, K)
            dy = self.arc_y[None] - y[near, None, None]
            out[near] = (dx * dx + dy * dy < self.reach * self.reach).any(axis=-1)
        return out

    def captured_action(
        self,
        probabilities: NDArray[np.floating],
        goal: NDArray[np.floating],
        allowed: NDArray[np.bool_] | None = None,
    ) -> NDArray[np.int64]:
        """(B,) the most probable allowed action that reaches the goal; -1 where none does.

        Args:
            probabilities: (B, A) the policy's action probabilities.
            goal: (B, >= 2) target poses in the robot frame.
            allowed: (B, A) the actions another filter (the shield) lets through; all by default.
        """
        reaching = self.reaching(goal)
        if allowed is not None:
            reaching &= allowed
        best = np.where(reaching, np.asarray(probabilities, dtype=np.float64), -np.inf).argmax(axis=1)
        captured: NDArray[np.int64] = np.where(reaching.any(axis=1), best, -1)
        return captured

    def choose(
        self,
        probabilities: NDArray[np.floating],
        goal: NDArray[np.floating],
        allowed: NDArray[np.bool_] | None = None,
    ) -> NDArray[np.int64]:
        """(B,) the most probable allowed action that reaches the goal, else the most probable
        allowed action. Args as :meth:`captured_action`."""
        scores = np.asarray(probabilities, dtype=np.float64)
        if allowed is not None:
            scores = np.where(allowed, scores, -np.inf)
        captured = self.captured_action(probabilities, goal, allowed)
        chosen: NDArray[np.int64] = np.where(captured >= 0, captured, scores.argmax(axis=1))
        return chosen
