"""Specialist tasks ``GetUp-<Robot>-v0``: train and evaluate on one robot.

``specialist_v0.env(robot="wolfgang")``, ``vec_env(robot, num_envs=16)``, ``spec(robot)``, ``TASK_IDS``.
"""

from getup_bench.tasks._family import FAMILIES

FAMILIES["specialist"].export(globals())
