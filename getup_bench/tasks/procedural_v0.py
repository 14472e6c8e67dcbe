"""The procedural task ``GetUp-Procedural-v0``: train on 64 sampled morphologies, zero-shot on all seven.

``procedural_v0.env()``, ``vec_env(num_envs=16)``, ``spec()``, ``TASK_IDS``.
"""

from getup_bench.tasks._family import FAMILIES

FAMILIES["procedural"].export(globals())
