"""Record episodes of the released UHG environment for the differential tests (tests/test_uhg_parity.py).

Runs under the released environment's own interpreter (numpy 1.26, MuJoCo 3.2.2), never under
getup-bench's. For each chosen start state of a robot's start-state cache it runs one episode of
the released policy (deterministic, tanh output x 2 pi rad/s) and records, at every control step,
the physics state before the step, the task state the step reads (pitch targets, previous action,
time ratio), the action, and what the step returned (observation, reward, termination,
truncation) plus the stand flag of the released evaluation (head within 20 % of its table height).

    python uhg_driver.py RUN_DIR ROBOT OUT.npz --policy P.onnx [--states 0,1,2 | --count N] [--steps N]
        [--noslip K] [--random-actions] [--seed S]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import types

import numpy as np


class _ShellInertiaMujoco(types.ModuleType):
    """``mujoco`` whose ``MjModel.from_xml_path`` gives massless meshes shell inertia."""

    def __init__(self, mujoco):
        super().__init__("mujoco")
        self._mujoco = mujoco
        self.MjModel = types.SimpleNamespace(from_xml_path=self._load)

    def __getattr__(self, name):
        return getattr(self._mujoco, name)

    def _load(self, path):
        mj = self._mujoco
        spec = mj.MjSpec.from_file(path)
        dens: dict[str, list[float]] = {}
        for g in spec.geoms:
            if g.type == mj.mjtGeom.mjGEOM_MESH:
                dens.setdefault(g.meshname, []).append(g.density)
        for m in spec.meshes:
            if all(d == 0 for d in dens.get(m.name, [1])):
                m.inertia = mj.mjtMeshInertia.mjMESH_INERTIA_SHELL
        return spec.compile()


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("run_dir")
    p.add_argument("robot")
    p.add_argument("out")
    p.add_argument("--policy", required=True)
    p.add_argument("--states", default="", help="cache indices (default: the first --count non-standing)")
    p.add_argument("--count", type=int, default=100)
    p.add_argument("--steps", type=int, default=1000, help="stop an episode after this many steps")
    p.add_argument("--noslip", type=int, default=None, help="override noslip_iterations")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--random-actions", action="store_true", help="uniform actions in +-2 pi instead of the policy")
    a = p.parse_args()
    sys.path.insert(0, a.run_dir)
    import mujoco
    import onnxruntime as ort
    from unified_humanoid_get_up_env.env import UnifiedHumanoidGetUpEnv
    from unified_humanoid_get_up_env.mujoco_simulator import simulator

    if tuple(int(x) for x in mujoco.__version__.split(".")[:2]) >= (3, 3):
        # Newer MuJoCo rejects nugus' near-zero-volume visual mesh when computing its inertia; the
        # mesh has no mass, so shell inertia changes nothing (getup-bench's loader does the same).
        simulator.mujoco = _ShellInertiaMujoco(mujoco)

    if a.noslip is not None:
        init = simulator.Simulator.__init__

        def patched(self, *args, **kwargs):
            init(self, *args, **kwargs)
            self.model.opt.noslip_iterations = a.noslip

        simulator.Simulator.__init__ = patched

    with contextlib.redirect_stdout(io.StringIO()):  # the env prints its robot list
        env = UnifiedHumanoidGetUpEnv(robot_name=[a.robot])
    cache = list(env.initial_config[0])
    height = env.desired_height
    sess = ort.InferenceSession(a.policy, providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(a.seed)

    def standing(h: float) -> bool:
        return abs(height - h) / height * 100 < 20

    if a.states:
        chosen = [int(s) for s in a.states.split(",")]
    else:  # the first non-standing start states, as the released numbers were measured
        chosen = []
        for i in range(len(cache)):
            env.initial_config[0] = [cache[i]]
            env.reset(seed=a.seed + i)
            if not standing(env.height_history[-1]):
                chosen.append(i)
            if len(chosen) == a.count:
                break

    rec: dict[str, list] = {k: [] for k in (
        "episode", "step", "qpos", "qvel", "act", "ctrl", "warmstart", "pitch_ctrl", "prev_action",
        "action", "obs", "reward", "done", "truncated", "stand",
    )}
    resets: dict[str, list] = {k: [] for k in ("index", "qpos", "ctrl", "obs", "time_ratio", "stand")}
    for e, i in enumerate(chosen):
        env.initial_config[0] = [cache[i]]
        obs, _ = env.reset(seed=a.seed + i)
        resets["index"].append(i)
        resets["qpos"].append(np.array(cache[i][0], float))
        resets["ctrl"].append(np.array(cache[i][1], float))
        resets["obs"].append(obs)
        resets["time_ratio"].append(env.time_ratio)
        resets["stand"].append(standing(env.height_history[-1]))
        for k in range(a.steps):
            d = env.sim.data
            rec["episode"].append(e)
            rec["step"].append(k + 1)
            rec["qpos"].append(d.qpos.copy())
            rec["qvel"].append(d.qvel.copy())
            rec["act"].append(d.act.copy())
            rec["ctrl"].append(d.ctrl.copy())
            rec["warmstart"].append(d.qacc_warmstart.copy())
            rec["pitch_ctrl"].append(np.array([env.sim.get_control(f"left_{j}") for j in env.dofs]))
            rec["prev_action"].append(np.array(env.previous_actions[-1], float))
            if a.random_actions:  # saturating actions reach the per-step clip and the ctrl ranges
                action = rng.uniform(-2 * np.pi, 2 * np.pi, 5)
            else:
                action = sess.run(None, {"observations": obs[None].astype(np.float32)})[0][0] * 2 * np.pi
            obs, reward, done, truncated, _ = env.step(action.astype(np.float64))
            rec["action"].append(action.astype(np.float64))
            rec["obs"].append(obs)
            rec["reward"].append(reward)
            rec["done"].append(done)
            rec["truncated"].append(truncated)
            rec["stand"].append(standing(env.height_history[-1]))
            if done or truncated:
                break
    out = {k: np.array(v) for k, v in rec.items()}
    out.update({f"reset_{k}": np.array(v) for k, v in resets.items()})
    out["height"] = np.array(height)
    out["noslip"] = np.array(env.sim.model.opt.noslip_iterations)
    out["mujoco"] = np.array(mujoco.__version__)
    np.savez_compressed(a.out, **out)


if __name__ == "__main__":
    main()
