"""The shared-policy task ``GetUp-All-v2``: train and evaluate on all seven robots.

Task v2: v1 with the morphology-fair reward. ``all_v2.env()``, ``vec_env(num_envs=16)``, ``spec()``, ``TASK_IDS``.
"""

from getup_bench.tasks._family import family

family("all", "v2").export(globals())
