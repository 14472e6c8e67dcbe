"""The procedural task ``GetUp-Procedural-v1``: train on 64 sampled morphologies, zero-shot on all seven.

Task v1: the paper's task, step for step the released environment. ``procedural_v1.env()``, ``vec_env(num_envs=16)``, ``spec()``, ``TASK_IDS``.
"""

from getup_bench.tasks._family import family

family("procedural", "v1").export(globals())
