"""The procedural task ``GetUp-Procedural-v2``: train on 64 sampled morphologies, zero-shot on all seven.

Task v2: v1 with the morphology-fair reward. ``procedural_v2.env()``, ``vec_env(num_envs=16)``, ``spec()``, ``TASK_IDS``.
"""

from getup_bench.tasks._family import family

family("procedural", "v2").export(globals())
