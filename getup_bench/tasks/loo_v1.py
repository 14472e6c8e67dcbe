"""Leave-one-out tasks ``GetUp-LOO-<Robot>-v1``: train on six robots; ``robot`` is held out (zero-shot).

Task v1: the paper's task, step for step the released environment. ``loo_v1.env(robot="wolfgang")``, ``vec_env(robot, num_envs=16)``, ``spec(robot)``, ``TASK_IDS``.
"""

from getup_bench.tasks._family import family

family("loo", "v1").export(globals())
