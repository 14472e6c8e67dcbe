"""Specialist tasks ``GetUp-<Robot>-v2``: train and evaluate on one robot.

Task v2: v1 with the morphology-fair reward. ``specialist_v2.env(robot="wolfgang")``, ``vec_env(robot, num_envs=16)``, ``spec(robot)``, ``TASK_IDS``.
"""

from getup_bench.tasks._family import family

family("specialist", "v2").export(globals())
