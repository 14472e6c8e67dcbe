"""Specialist tasks ``GetUp-<Robot>-v1``: train and evaluate on one robot.

Task v1: the paper's task, step for step the released environment. ``specialist_v1.env(robot="wolfgang")``, ``vec_env(robot, num_envs=16)``, ``spec(robot)``, ``TASK_IDS``.
"""

from getup_bench.tasks._family import family

family("specialist", "v1").export(globals())
