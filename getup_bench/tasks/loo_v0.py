"""Leave-one-out tasks ``GetUp-LOO-<Robot>-v0``: train on six robots; ``robot`` is held out (zero-shot).

``loo_v0.env(robot="wolfgang")``, ``vec_env(robot, num_envs=16)``, ``spec(robot)``, ``TASK_IDS``.
"""

from getup_bench.tasks._family import FAMILIES

FAMILIES["loo"].export(globals())
