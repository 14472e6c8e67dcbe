"""The batched get-up task: episode state, resets, domain randomization and one control step.

:class:`GetUpCore` runs on any :class:`~getup_bench.backends.base.Backend` and computes everything
with the backend's array namespace, so the CPU (numpy) and GPU (torch) paths share one definition.
The Gymnasium fronts (``getup_bench.tasks.envs``) and the rsl-rl wrapper sit on top of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from getup_bench._lagged import LaggedCopies
from getup_bench.backends.base import Backend
from getup_bench.robots.robot import PITCH_DOFS, Robot
from getup_bench.tasks import semantics as sem
from getup_bench.tasks.banks import Bank, posture_index
from getup_bench.tasks.spec import DomainRandomization


class Sampler:
    """Uniform draws in the backend's namespace (numpy Generator or torch Generator)."""

    def __init__(self, xp, device: str, seed: int | None):
        self.xp = xp
        self.device = device
        self.torch = xp.__name__.endswith("torch")
        self.seed(seed)

    def seed(self, seed: int | None) -> None:
        if self.torch:
            import torch

            self.gen = torch.Generator(device=self.device)
            self.gen.manual_seed(int(np.random.SeedSequence(seed).generate_state(1)[0]))
        else:
            self.gen = np.random.default_rng(seed)

    def uniform(self, low, high, shape):
        if self.torch:
            import torch

            u = torch.rand(shape, generator=self.gen, device=self.device, dtype=torch.float64)
            return low + (high - low) * u
        return self.gen.uniform(low, high, size=shape)

    def integers(self, high: int, shape):
        if self.torch:
            import torch

            return torch.randint(0, int(high), shape, generator=self.gen, device=self.device)
        return self.gen.integers(0, high, size=shape)


#: The lift (GetUpCore.lift_share) helps only a trunk within this angle of upright: sitting up is
#: the robot's own work, rising from sitting is what the lift makes easy to discover.
LIFT_MAX_TILT_DEG = 60.0


@dataclass
class StepResult:
    obs: object
    reward: object
    terminated: object
    truncated: object
    success: object  # meaningful where terminated | truncated
    time_to_stand: object  # s, NaN where not standing at the end
    unstable: object


def torso_length(robot: Robot) -> float:
    """Vertical distance hip-pitch to shoulder-pitch at the nominal pose (scale for CoM offsets)."""
    m = robot.model
    d = mujoco.MjData(m)
    d.qpos[:] = robot.nominal_qpos
    mujoco.mj_kinematics(m, d)
    jid = lambda n: m.actuator_trnid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n), 0]  # noqa: E731
    return float(abs(d.xanchor[jid("left_shoulder_pitch"), 2] - d.xanchor[jid("left_hip_pitch"), 2]))


class GetUpCore:
    """Batched episodes of the get-up task (any :class:`~getup_bench.tasks.semantics.Semantics`)."""

    def __init__(
        self,
        backend: Backend,
        banks: list[Bank],
        randomization: DomainRandomization,
        seed: int | None = None,
        semantics: sem.Semantics = sem.V0,
    ):
        if len(banks) != len(backend.robots):
            raise ValueError("one bank per backend robot is required")
        self.backend = backend
        self.sem = semantics
        self.dr = randomization
        self.randomize = any(
            getattr(randomization, f) > 0
            for f in ("mass", "com", "ground_friction", "actuator_friction", "servo_gain")
        )
        xp, dev = backend.xp, backend.device
        self.xp = xp
        self.sampler = Sampler(xp, dev, seed)
        n = backend.num_envs
        f64 = xp.float64
        self.robots = backend.robots
        self.robot_names = np.array([r.name for r in self.robots])
        self.banks = banks
        self._bank_qpos = [backend.asarray(b.qpos, f64) for b in banks]
        self._bank_ctrl = [backend.asarray(b.ctrl, f64) for b in banks]
        self._bank_source = [
            backend.asarray(np.zeros(len(b), np.int64) if b.sources is None else b.sources, xp.int64)
            for b in banks
        ]
        lo = np.stack([r.pitch_ctrlrange[:, 0] for r in self.robots])
        hi = np.stack([r.pitch_ctrlrange[:, 1] for r in self.robots])
        self._ctrl_lo, self._ctrl_hi = backend.asarray(lo, f64), backend.asarray(hi, f64)
        self._nominal_h = backend.asarray([sem.nominal_head_height(r, semantics) for r in self.robots], f64)
        # On the backend's device once: each reset tiles them there (a host array would be a
        # blocking host-to-device copy per field and reset on CUDA).
        self._nominal_fields = [
            {k: backend.asarray(v, f64) for k, v in backend.default_model_fields(i).items()}
            for i in range(len(self.robots))
        ]
        self._torso_len = [torso_length(r) for r in self.robots]
        # v1: the shoulder-roll hold targets are written after the reset's physics step (upstream).
        self._arms_in = [_arms_in_targets(r) for r in self.robots]
        zeros = lambda *s: xp.zeros(s, dtype=f64, device=dev) if _is_torch(xp) else np.zeros(s)  # noqa: E731
        self.ctrl = zeros(n, 5)
        self.prev_action = zeros(n, 5)
        self.time_ratio = zeros(n) + 1.0
        # The IMU mounting offset, drawn per episode, as the rotation the observation applies.
        self.imu_rotation = (
            zeros(n, 3, 3) + backend.asarray(np.eye(3), f64) if randomization.imu_offset_deg > 0 else None
        )
        self.steps = xp.zeros(n, dtype=xp.int64, device=dev) if _is_torch(xp) else np.zeros(n, np.int64)
        self.stand = self.steps > 0
        self.stand_step = self.steps * 0
        # The true (undelayed) head height as a fraction of H and trunk pitch after the last step.
        self.relative_head_height = zeros(n)
        self.pitch = zeros(n)
        #: The start posture of each slot's episode (index into tasks.banks.POSTURES).
        self.start_posture = self.steps * 0
        #: Where each slot's episode started (index into tasks.banks.START_SOURCES): 0, the task's
        #: own bank (or an explicit state); else the posed kind (crouch, seat) that
        #: :func:`~getup_bench.tasks.banks.with_start_shares` appended.
        self.start_source = self.steps * 0
        #: Training aid (off: 0): an upward force on the trunk of this share of the robot's weight,
        #: applied in every step whose trunk starts within LIFT_MAX_TILT_DEG of upright. One share
        #: for every slot, or an array of one per slot.
        self.lift_share = 0.0
        self._weight = backend.asarray(
            [r.total_mass * float(np.linalg.norm(r.model.opt.gravity)) for r in self.robots], f64
        )
        self._lift = zeros(n)
        self._lift_held = False  # a nonzero lift is held by the backend
        # On CUDA, non-finite actions are checked one step late (no host wait per step): the step
        # that gets them holds those envs' targets and the next step (or check_actions) raises.
        self.lag_action_check = _is_torch(xp) and str(dev).startswith("cuda")
        self._bad_actions = LaggedCopies(cuda=self.lag_action_check)
        self._nsteps = 0

    # --- resets -----------------------------------------------------------------------------
    def robot_of(self, ids):
        return self.backend.env_robot[ids]

    def reset(self, ids, robots=None, qpos=None, ctrl=None, bank_index=None):
        """Reset slots ``ids`` and return their observations.

        By default each slot draws its robot (where the backend allows) and a bank state. Give
        ``robots`` (per slot robot index) and either ``bank_index`` (per slot) or explicit
        ``qpos``/``ctrl`` (list per slot, robot-specific lengths) to start from chosen states.
        """
        xp, be = self.xp, self.backend
        ids = be.asarray(ids, xp.int64)
        k = int(ids.shape[0])
        if k == 0:
            return None
        if robots is None:
            if be.can_switch_robots and len(self.robots) > 1:
                robots = self.sampler.integers(len(self.robots), (k,))
            else:
                robots = self.robot_of(ids)
        elif not be.can_switch_robots and len(self.robots) > 1:
            self._check_bound_robots(ids, robots)
        robots = be.asarray(robots, xp.int64)
        single = len(self.robots) == 1  # every slot is robot 0: no nonzero() (a device sync)
        held = []
        for r in range(len(self.robots)):
            sel = xp.arange(k, dtype=xp.int64, device=be.device) if single else xp.nonzero(robots == r)[0]
            if int(sel.shape[0]) == 0:
                continue
            rid = ids[sel]
            if qpos is not None:
                q = be.asarray(np.stack([qpos[int(j)] for j in _to_np(sel)]), xp.float64)
                c = be.asarray(np.stack([ctrl[int(j)] for j in _to_np(sel)]), xp.float64)
                self.start_source[rid] = 0
            else:
                if bank_index is None:
                    idx = self.sampler.integers(self._bank_qpos[r].shape[0], (int(sel.shape[0]),))
                else:
                    idx = be.asarray(bank_index, xp.int64)[sel]
                q, c = self._bank_qpos[r][idx], self._bank_ctrl[r][idx]
                self.start_source[rid] = self._bank_source[r][idx]
            be.set_state(rid, r, q, c)
            if self.randomize:
                be.set_model_fields(rid, r, self._sample_fields(r, int(sel.shape[0])))
            self.ctrl[rid] = c[:, self.robots[r].pitch_actuators[0]]
            held.append((rid, r, c))
        if self._lift_held:  # no lift in the reset's physics step
            self._lift[ids] = 0.0
            be.set_lift(self._lift)
        be.advance(ids, 1)  # upstream takes one physics step after writing the state
        if self.sem.q_after_step:  # ... and only then takes the arms in (shoulder roll -/+5 deg)
            for rid, r, c in held:
                cols, values = self._arms_in[r]
                if cols.size:
                    c = c.clone() if hasattr(c, "clone") else c.copy()
                    c[:, cols] = be.asarray(values, c.dtype)
                    be.set_ctrl(rid, r, c)
        lo, hi = self.sem.time_ratio_range
        self.time_ratio[ids] = self.sampler.uniform(lo, hi, (k,))
        if self.imu_rotation is not None:
            a = np.deg2rad(self.dr.imu_offset_deg)
            self.imu_rotation[ids] = sem.euler_to_mat(self.sampler.uniform(-a, a, (k, 3)))
        self.prev_action[ids] = 0.0
        self.steps[ids] = 0
        self.stand[ids] = False
        self.stand_step[ids] = 0
        block = be.read()[ids]
        now = sem.Readings.parse(block)
        self.start_posture[ids] = posture_index(sem.trunk_pitch(now.trunk_quat))
        off = None if self.imu_rotation is None else self.imu_rotation[ids]
        q = be.read_q()[ids] if self.sem.q_after_step else now.q
        h = sem.head_height(now.head_z, now.feet_z, self.sem)
        return sem.observation(
            q, q, self.ctrl[ids], now.trunk_quat, now.gyro, h, self.prev_action[ids], off, self.sem
        )

    def _check_bound_robots(self, ids, robots) -> None:
        """Explicit ``robots`` on a backend whose slots are bound to robots must be the slots' own."""
        own = _to_np(self.robot_of(ids)).astype(np.int64)
        want = np.broadcast_to(np.asarray(_to_np(robots), np.int64).reshape(-1), own.shape)
        if (bad := np.flatnonzero(own != want)).size:
            j = int(bad[0])
            raise ValueError(
                f"the {self.backend.name} backend binds each slot to one robot: slot "
                f"{int(_to_np(ids)[j])} is {self.robot_names[own[j]]}, not {self.robot_names[want[j]]} "
                f"({bad.size} slot(s) asked for another robot). Reset slots as their own robot "
                "(options without 'robot'), use a task of that robot alone, or backend='mujoco', "
                "whose slots can switch robots"
            )

    def _sample_fields(self, r: int, k: int) -> dict:
        """Domain-randomized model fields for ``k`` slots of robot ``r`` (see DomainRandomization)."""
        nominal, dr, u = self._nominal_fields[r], self.dr, self.sampler.uniform
        if _is_torch(self.xp):
            f = {name: v.expand(k, *v.shape).clone() for name, v in nominal.items()}
        else:
            f = {name: np.tile(v, (k,) + (1,) * v.ndim) for name, v in nominal.items()}
        nbody = nominal["body_mass"].shape[0]
        scale = u(1 - dr.mass, 1 + dr.mass, (k, nbody))
        f["body_mass"] = f["body_mass"] * scale
        f["body_inertia"] = f["body_inertia"] * scale[:, :, None]
        trunk = self.robots[r].trunk_body
        shift = u(-dr.com, dr.com, (k, 3)) * self._torso_len[r]
        f["body_ipos"][:, trunk] = f["body_ipos"][:, trunk] + shift
        f["geom_friction"][:, :, 0] = f["geom_friction"][:, :, 0] * u(
            1 - dr.ground_friction, 1 + dr.ground_friction, (k, 1)
        )
        nv = nominal["dof_damping"].shape[0]
        fr = u(1 - dr.actuator_friction, 1 + dr.actuator_friction, (k, nv))
        f["dof_frictionloss"] = f["dof_frictionloss"] * fr
        f["dof_damping"] = f["dof_damping"] * fr
        nu = nominal["actuator_gainprm"].shape[0]
        g = u(1 - dr.servo_gain, 1 + dr.servo_gain, (k, nu))
        f["actuator_gainprm"][:, :, 0] = f["actuator_gainprm"][:, :, 0] * g
        f["actuator_biasprm"][:, :, 1] = f["actuator_biasprm"][:, :, 1] * g
        f["actuator_biasprm"][:, :, 2] = f["actuator_biasprm"][:, :, 2] * g
        return f

    # --- stepping ---------------------------------------------------------------------------
    def step(self, action) -> StepResult:
        xp, s = self.xp, self.sem
        action = self.backend.asarray(action, xp.float64)
        if action.shape != self.ctrl.shape:
            raise ValueError(f"action must have shape {tuple(self.ctrl.shape)} (envs x {len(PITCH_DOFS)})")
        self._nsteps += 1
        bad = ~xp.all(xp.isfinite(action), axis=-1)
        if self.lag_action_check:
            self._bad_actions.push(f"step {self._nsteps}", bad)
            action = xp.where(bad[:, None], xp.zeros_like(action), action)
        elif bool(xp.any(bad)):
            self._raise_bad_actions(_to_np(bad), f"step {self._nsteps}", f"step {self._nsteps}")
        action = xp.clip(action, -s.vmax, s.vmax)
        robot = self.backend.env_robot
        target = sem.next_ctrl(
            self.ctrl, action, self.time_ratio, self._ctrl_lo[robot], self._ctrl_hi[robot], s
        )
        if self._lift_wanted() or self._lift_held:
            self._hold_lift(robot)
        blocks, ok = self.backend.step(self.ctrl, target, s.substeps, s.taps)
        delayed, lagged, final = (sem.Readings.parse(blocks[i]) for i in range(3))
        q = self.backend.read_q() if s.q_after_step else final.q
        gyro = delayed.gyro if s.gyro_delayed else final.gyro
        shown = self.prev_action if s.obs_previous_action else action
        h_seen = sem.head_height(delayed.head_z, delayed.feet_z, s)
        obs = sem.observation(
            q, lagged.q, target, delayed.trunk_quat, gyro, h_seen, shown, self.imu_rotation, s
        )
        h = sem.head_height(final.head_z, final.feet_z, s)
        pitch = sem.trunk_pitch(final.trunk_quat)
        nominal = self._nominal_h[robot]
        balance = final.head_over_feet if s.balance_term else None
        rew = sem.reward(h, pitch, action, self.prev_action, final.self_contact, nominal, s, balance)
        self.steps += 1
        ok = self.backend.asarray(ok)
        terminated = sem.terminated(pitch, final.gyro, s) | ~ok
        truncated = (self.steps >= s.max_steps) & ~terminated
        band = sem.in_stand_band(h, nominal, s) & ok
        self.stand_step = xp.where(band & ~self.stand, self.steps, self.stand_step)
        self.stand = band
        success = self.stand & ~terminated
        tts = self.stand_step * s.control_dt - s.time_to_stand_lag
        tts = xp.where(success, tts, xp.full_like(rew, float("nan")))
        # A blown-up slot returns finite zeros; it is terminated and reset by the front.
        obs = xp.where(ok[:, None], obs, xp.zeros_like(obs))
        rew = xp.where(ok, rew, xp.zeros_like(rew))
        self.ctrl = target
        self.prev_action = action
        self.relative_head_height, self.pitch = h / nominal, pitch
        if self.lag_action_check:  # the previous step's actions, long since on the host
            self._check_actions(keep=1, detected=f"step {self._nsteps}")
        return StepResult(obs, rew, terminated, truncated, success, tts, ~ok)

    def trunk_up(self):
        """cos of each slot's trunk tilt from vertical in the current state."""
        return _trunk_up(sem.Readings.parse(self.backend.read()).trunk_quat)

    def _hold_lift(self, robot) -> None:
        """Set this step's trunk lift (see :attr:`lift_share`) from the tilt the step starts at."""
        upright = self.trunk_up() > np.cos(np.deg2rad(LIFT_MAX_TILT_DEG))
        self._lift = self.xp.where(upright, self._weight[robot] * self.lift_share, self._lift * 0)
        self.backend.set_lift(self._lift)
        self._lift_held = self._lift_wanted()

    def _lift_wanted(self) -> bool:
        share = self.lift_share
        return share > 0 if isinstance(share, float | int) else bool(self.xp.any(share > 0))

    def close(self) -> None:
        """Close the backend (which checks its last call), after checking the last actions."""
        try:
            self.check_actions()
        finally:
            self.backend.close()

    def check_actions(self) -> None:
        """Raise if an action not yet checked was NaN or infinite (CUDA checks one step late)."""
        self._check_actions(keep=0, detected="check_actions()")

    def _check_actions(self, keep: int, detected: str) -> None:
        for call, bad in self._bad_actions.pop(keep):
            if bad.any():
                self._raise_bad_actions(bad, call, detected)

    @staticmethod
    def _raise_bad_actions(bad: np.ndarray, call: str, detected: str) -> None:
        envs = np.flatnonzero(bad).tolist()
        where = (
            call if detected == call else f"{call} (detected in {detected}; those envs held their targets)"
        )
        raise ValueError(
            f"action is NaN or infinite for envs {envs} in {where}; actions must be finite rad/s"
        )


def _trunk_up(quat):
    """cos of the trunk's tilt from vertical: z of its up axis, from (N, 4) wxyz quaternions."""
    return 1 - 2 * (quat[:, 1] ** 2 + quat[:, 2] ** 2)


def _arms_in_targets(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Actuator ids and targets of the shoulder rolls taken in after a reset (as in hold_ctrl)."""
    m, hold = robot.model, robot.hold_ctrl()
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{s}_shoulder_roll") for s in ("left", "right")]
    ids = np.array([i for i in ids if i >= 0], dtype=np.int64)
    return ids, hold[ids]


def _is_torch(xp) -> bool:
    return xp.__name__.endswith("torch")


def _to_np(x) -> np.ndarray:
    return x.cpu().numpy() if hasattr(x, "cpu") else np.asarray(x)
