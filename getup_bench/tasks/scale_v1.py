"""Morphology-scaling tasks ``GetUp-Scale-<Target>-k<k>-v1``: train on k robots, zero-shot on ``target``.

Task v1: the paper's task, step for step the released environment. ``scale_v1.env(target="wolfgang", k=3)``, ``vec_env(target, k, num_envs=16)``, ``spec(target, k)``, ``TASK_IDS``.
"""

from getup_bench.tasks._family import family

family("scale", "v1").export(globals())
