"""The shared-policy task ``GetUp-All-v0``: train and evaluate on all seven robots.

``all_v0.env()``, ``vec_env(num_envs=16)``, ``spec()``, ``TASK_IDS``.
"""

from getup_bench.tasks._family import FAMILIES

FAMILIES["all"].export(globals())
