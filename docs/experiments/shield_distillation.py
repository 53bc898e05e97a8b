"""How much of its teacher's shield a distilled student learned: on the states its teacher visits,
where the shield changes the teacher's choice and where it does not.

    python docs/experiments/shield_distillation.py STUDENT.pt [--teacher pedsimkit/data/ppo_psd_mixed_base.pt]
        [--horizon 0.6] [--steps 300] [--seed 4242]

The teacher (the shielded policy) drives the 32 robots of its training mixture for ``--steps``
steps on scenes of seed ``--seed`` (not a demonstration seed). In every state the teacher's own
network proposes its most probable action, the shield keeps or replaces it, and the student (and
the unshielded teacher network) choose greedily. Prints, for the states where the shield replaced
the network's choice and for the others: how many, how often the student's choice is the
shielded teacher's, and how often the student's choice is vetoed.
"""

from __future__ import annotations

import argparse

import numpy as np

from pedsimkit.core.plugins import get_registry
from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.envs.batched import CrowdNavVecEnv
from pedsimkit.envs.config import EnvConfig

SHIPPED_L = "pedsimkit/data/ppo_psd_mixed_base.pt"


def index_of(commands: np.ndarray) -> np.ndarray:
    """(B,) action indices of (B, 2) commands that are rows of DISCRETE_ACTIONS."""
    return np.array([int(np.flatnonzero((c == DISCRETE_ACTIONS).all(axis=1))[0]) for c in commands])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("student")
    parser.add_argument("--teacher", default=SHIPPED_L)
    parser.add_argument("--horizon", type=float, default=0.6)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--seed", type=int, default=4242)
    args = parser.parse_args()
    if args.horizon <= 0 or args.steps < 1:
        parser.error("--horizon must be > 0 and --steps >= 1")
    registry = get_registry()
    teacher = registry.policy("ppo", {"checkpoint": args.teacher, "shield_horizon": args.horizon})
    network = registry.policy("ppo", {"checkpoint": args.teacher})
    student = registry.policy("ppo", {"checkpoint": args.student})
    assert teacher.shield is not None
    env_config = EnvConfig.model_validate(teacher.loaded.config.env.model_dump())
    env_config.seed = args.seed
    env = CrowdNavVecEnv(env_config)
    observation = env.observe()
    overridden, agree, student_vetoed = [], [], []
    for _ in range(args.steps):
        reads = {k: observation[k] for k in teacher.loaded.groups}
        taught = index_of(teacher.act_per_agent(reads))
        proposed = index_of(network.act_per_agent(reads))
        chosen = index_of(student.act_per_agent({k: observation[k] for k in student.loaded.groups}))
        vetoed = teacher.shield.effective_vetoes(reads["sensor_map"], reads.get("ped_map"))
        present = env.world.state.robots.present[env.agent_env, env.agent_robot]
        overridden.append((taught != proposed)[present])
        agree.append((chosen == taught)[present])
        student_vetoed.append(vetoed[np.arange(len(chosen)), chosen][present])
        observation, *_ = env.step(taught)
    overridden_all, agree_all, vetoed_all = (np.concatenate(x) for x in (overridden, agree, student_vetoed))
    print(f"student {args.student}, teacher {args.teacher} + {args.horizon:g} s shield, {len(agree_all)} states")
    print("| states | count | student = shielded teacher | student's choice vetoed |")
    print("|---|---|---|---|")
    for label, rows in (("shield replaced the network's choice", overridden_all), ("shield kept it", ~overridden_all)):
        count = int(rows.sum())
        print(
            f"| {label} | {count} | {agree_all[rows].mean() if count else float('nan'):.3f} | "
            f"{vetoed_all[rows].mean() if count else float('nan'):.3f} |"
        )


if __name__ == "__main__":
    main()
