"""Morphology-scaling tasks ``GetUp-Scale-<Target>-k<k>-v0``: train on k robots, zero-shot on ``target``.

``target`` is ``"wolfgang"`` or ``"sigmaban"``; ``k`` is 1..6 or ``"diverse3"`` (Bez1+Bez3+NUgus).
``scale_v0.env(target="wolfgang", k=3)``, ``vec_env(target, k, num_envs=16)``, ``spec(target, k)``,
``TASK_IDS``.
"""

from getup_bench.tasks._family import FAMILIES

FAMILIES["scale"].export(globals())
