"""Leave-one-out tasks ``GetUp-LOO-<Robot>-v2``: train on six robots; ``robot`` is held out (zero-shot).

Task v2: v1 with the morphology-fair reward. ``loo_v2.env(robot="wolfgang")``, ``vec_env(robot, num_envs=16)``, ``spec(robot)``, ``TASK_IDS``.
"""

from getup_bench.tasks._family import family

family("loo", "v2").export(globals())
