"""Morphology-scaling tasks ``GetUp-Scale-<Target>-k<k>-v2``: train on k robots, zero-shot on ``target``.

Task v2: v1 with the morphology-fair reward. ``scale_v2.env(target="wolfgang", k=3)``, ``vec_env(target, k, num_envs=16)``, ``spec(target, k)``, ``TASK_IDS``.
"""

from getup_bench.tasks._family import family

family("scale", "v2").export(globals())
