"""The shared-policy task ``GetUp-All-v1``: train and evaluate on all seven robots.

Task v1: the paper's task, step for step the released environment. ``all_v1.env()``, ``vec_env(num_envs=16)``, ``spec()``, ``TASK_IDS``.
"""

from getup_bench.tasks._family import family

family("all", "v1").export(globals())
