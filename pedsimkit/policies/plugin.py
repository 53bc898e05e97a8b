"""Entry-point module of pedsimkit's built-in policies."""

from __future__ import annotations

from collections.abc import Sequence

from pedsimkit.core.hookspecs import hookimpl
from pedsimkit.core.policy import Policy
from pedsimkit.policies.lookahead import LookaheadUnicycle
from pedsimkit.policies.ppo_plugin import PPOPolicy
from pedsimkit.policies.straight import StraightToGoal


@hookimpl
def pedsimkit_policies() -> Sequence[type[Policy]]:
    # The ORCA baseline imports the orca behaviour module (numba); loaded here, not at import.
    from pedsimkit.policies.orca_robot import OrcaRobot, OrcaUnicycle

    return [StraightToGoal, PPOPolicy, OrcaRobot, OrcaUnicycle, LookaheadUnicycle]
