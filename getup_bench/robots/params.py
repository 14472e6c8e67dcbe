"""Compact parameter sets of the built-in parametric kid-size humanoids.

A :class:`RobotParams` describes one robot in a world-aligned frame at qpos0 (the standing pose):
every link is a body whose frame sits on its joint anchor, ``pos`` is that anchor relative to the
parent's anchor, and mass properties are relative to the anchor. Only the left side is given; the
right side is its mirror image in y. Links and the DoF that moves them:

=========  ==============  =========  ==============
link       joint           link       joint
=========  ==============  =========  ==============
trunk      free (root)     shoulder   shoulder_pitch
hip_yaw    hip_yaw         upper_arm  shoulder_roll
hip_roll   hip_roll        forearm    elbow
thigh      hip_pitch       neck       head_yaw
shank      knee            head       head_pitch
ankle      ankle_pitch
foot       ankle_roll
=========  ==============  =========  ==============

The trunk frame is the midpoint of the two hip-pitch anchors. Without shoulder_roll (bez1, bez3) the
upper arm is welded to the shoulder link. Axis conventions (left side, world frame at qpos0): pitch
about +y, roll about +x, yaw about +z, except shoulder_roll about -x (negative = arm outwards). The
right side accepts the same ctrl for the mirror pose, except shoulder_roll, which takes the opposite
ctrl (so the reset hold of -5 deg / +5 deg is symmetric).

The numbers of the seven built-in robots were measured on the upstream UHG models
(``tools/extract_figures.py``); masses, gains, ranges, damping, armature and frictionloss are the
upstream figures.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

Vec3 = tuple[float, float, float]
Range = tuple[float, float]


# Canonical left-side axis of each DoF (world frame at qpos0).
CANONICAL_AXES: dict[str, Vec3] = {
    "shoulder_pitch": (0.0, 1.0, 0.0),
    "shoulder_roll": (-1.0, 0.0, 0.0),
    "elbow": (0.0, 1.0, 0.0),
    "hip_yaw": (0.0, 0.0, 1.0),
    "hip_roll": (1.0, 0.0, 0.0),
    "hip_pitch": (0.0, 1.0, 0.0),
    "knee": (0.0, 1.0, 0.0),
    "ankle_pitch": (0.0, 1.0, 0.0),
    "ankle_roll": (1.0, 0.0, 0.0),
    "head_yaw": (0.0, 0.0, 1.0),
    "head_pitch": (0.0, 1.0, 0.0),
}


@dataclass(frozen=True)
class Servo:
    """A position servo and the joint friction terms of its motor (one upstream servo class)."""

    kp: float  # N·m/rad
    forcerange: Range  # N·m
    damping: float  # N·m·s/rad
    armature: float  # kg·m^2
    frictionloss: float  # N·m
    kv: float = 0.0  # N·m·s/rad
    forcelimited: bool = True


@dataclass(frozen=True)
class Dof:
    """An actuated hinge (left side or head): servo, ctrl range, axis and joint limit."""

    servo: Servo
    ctrlrange: Range  # rad
    axis: Vec3 | None = None  # world axis at qpos0; None: CANONICAL_AXES
    range: Range | None = None  # joint limit (rad); None: unlimited
    ctrllimited: bool = True


@dataclass(frozen=True)
class Link:
    """A rigid link: joint anchor relative to the parent's anchor, mass, centre of mass, inertia."""

    pos: Vec3
    mass: float
    com: Vec3  # relative to the anchor
    inertia: Vec3  # diagonal about the com, world-aligned axes


@dataclass(frozen=True)
class Box:
    """An axis-aligned box: centre and half sizes."""

    center: Vec3
    half: Vec3


@dataclass(frozen=True)
class Capsule:
    """A capsule between two points of a body frame."""

    start: Vec3
    end: Vec3
    radius: float


@dataclass(frozen=True)
class Dofs:
    """The actuated joints; ``None`` where the robot lacks the DoF."""

    shoulder_pitch: Dof
    shoulder_roll: Dof | None
    elbow: Dof
    hip_yaw: Dof
    hip_roll: Dof
    hip_pitch: Dof
    knee: Dof
    ankle_pitch: Dof
    ankle_roll: Dof
    head_yaw: Dof | None
    head_pitch: Dof | None


@dataclass(frozen=True)
class RobotParams:
    """One kid-size humanoid: links, sites, primitive collision shapes and servos."""

    name: str
    trunk: Link  # pos unused (the free joint places the trunk)
    hip_yaw: Link  # pos relative to the trunk frame
    hip_roll: Link
    thigh: Link
    shank: Link
    ankle: Link
    foot: Link
    shoulder: Link  # pos relative to the trunk frame
    upper_arm: Link
    forearm: Link
    neck: Link  # pos relative to the trunk frame
    head: Link
    sole: Vec3  # foot site relative to the foot anchor (upstream's place, at or just above the sole)
    hand: Vec3  # farthest forearm point relative to the elbow anchor
    camera: Vec3  # head site relative to the head anchor
    trunk_site: Vec3  # relative to the trunk frame
    imu_site: Vec3  # relative to the trunk frame
    trunk_box: Box  # relative to the trunk frame
    foot_box: Box  # in the sole frame, relative to the foot site; its bottom face is the sole
    head_box: Box  # relative to the head anchor
    thigh_radius: float  # capsules from anchor to anchor
    shank_radius: float
    upper_arm_radius: float
    forearm_radius: float  # capsule from the elbow to the hand point
    dofs: Dofs
    sole_pitch: float = 0.0  # sole frame pitch (rad) at qpos0; nugus: 0.2, it stands on its toes there
    # Optional collision capsule on the hip-yaw link (left side, in its frame). Left out of the repr, so
    # that the names of sampled morphologies (a digest of their repr) do not depend on the field.
    hip_yaw_capsule: Capsule | None = field(default=None, repr=False)

    @property
    def n_actuators(self) -> int:
        """Number of actuators (18 or 20 for the built-ins)."""
        d = self.dofs
        per_side = 8 + (d.shoulder_roll is not None)
        return 2 * per_side + (d.head_yaw is not None) + (d.head_pitch is not None)


# Generated by tools/extract_figures.py from the upstream UHG models (figures only).
AX12 = Servo(kp=12.5, forcerange=(-2.5, 2.5), damping=0.3, armature=0.012, frictionloss=0.09)
OP3_ROT_SERVO = Servo(kp=21.1, forcerange=(-5.0, 5.0), damping=1.084, armature=0.045, frictionloss=0.03)
MX64 = Servo(kp=12.5, forcerange=(-5.0, 5.0), damping=0.66, armature=0.012, frictionloss=0.09)
MX64_BEZ3 = Servo(
    kp=10.0,
    forcerange=(-5.0, 5.0),
    damping=1.084,
    armature=0.045,
    frictionloss=0.0,
    kv=3.33,
    forcelimited=False,
)
MX106 = Servo(kp=21.0, forcerange=(-8.0, 8.0), damping=1.7, armature=0.025, frictionloss=0.1)
MX64_14 = Servo(kp=12.5, forcerange=(-7.3, 7.3), damping=0.65, armature=0.012, frictionloss=0.09)
MX106_14 = Servo(kp=21.0, forcerange=(-10.0, 10.0), damping=1.7, armature=0.025, frictionloss=0.1)
XH540 = Servo(kp=21.0, forcerange=(-11.7, 11.7), damping=1.7, armature=0.025, frictionloss=0.1)

BUILTIN_PARAMS: dict[str, RobotParams] = {
    "bez1": RobotParams(
        name="bez1",
        trunk=Link(
            pos=(0.0, 0.0, 0.0),
            mass=1.529,
            com=(-0.00525, -0.00174, 0.10375),
            inertia=(0.004323, 0.005198, 0.003567),
        ),
        hip_yaw=Link(
            pos=(0.0, 0.035, 0.0), mass=0.00936, com=(0.00037, 0.0, 0.01689), inertia=(2e-06, 5e-06, 4e-06)
        ),
        hip_roll=Link(
            pos=(0.0, 0.0, 0.0),
            mass=0.15319,
            com=(-0.02093, 0.0, -0.01131),
            inertia=(4.1e-05, 0.000118, 0.000106),
        ),
        thigh=Link(
            pos=(0.0, 0.0, 0.0),
            mass=0.02144,
            com=(0.00194, 0.00014, -0.04694),
            inertia=(2.5e-05, 1.6e-05, 1e-05),
        ),
        shank=Link(
            pos=(0.0, 0.0, -0.089), mass=0.08655, com=(0.0, 0.0, -2e-05), inertia=(5.4e-05, 4.6e-05, 1.9e-05)
        ),
        ankle=Link(
            pos=(0.0, 0.0, -0.0827),
            mass=0.15319,
            com=(-2e-05, 0.0, 1e-05),
            inertia=(4.1e-05, 0.000118, 0.000106),
        ),
        foot=Link(
            pos=(0.0, 0.0, 0.0), mass=0.02322, com=(-0.02094, 0.0, 0.01131), inertia=(6e-06, 1.8e-05, 2.2e-05)
        ),
        shoulder=Link(
            pos=(-0.0292, 0.0725, 0.156),
            mass=0.00021,
            com=(0.0, 0.02579, -0.04955),
            inertia=(0.0002824, 0.0002744, 2.433e-05),
        ),
        upper_arm=Link(pos=(0.0, 0.0, 0.0), mass=0.0, com=(0.0, 0.0, 0.0), inertia=(0.0, 0.0, 0.0)),
        forearm=Link(
            pos=(0.0, 0.0, -0.1),
            mass=0.0457,
            com=(0.0, 0.0245, -0.05461),
            inertia=(0.000113, 0.000107, 1.2e-05),
        ),
        neck=Link(
            pos=(0.0105, 0.0, 0.21475),
            mass=0.01129,
            com=(0.0, -0.00065, 0.00925),
            inertia=(5.49e-06, 1.43e-06, 4.95e-06),
        ),
        head=Link(
            pos=(0.0, 0.0, 0.024),
            mass=0.292,
            com=(0.02342, 0.0018, 0.02634),
            inertia=(0.00021059, 0.00021103, 0.00016104),
        ),
        sole=(0.0, 0.0, -0.023),
        hand=(-0.00976, 0.044, -0.11098),
        camera=(0.015, 0.00145, 0.0474),
        trunk_site=(-0.0135, 0.0, 0.036),
        imu_site=(-0.0135, 0.0, 0.116),
        trunk_box=Box(center=(-0.01427, 0.0, 0.12057), half=(0.06477, 0.0485, 0.09717)),
        foot_box=Box(center=(0.00225, 0.00397, 0.01625), half=(0.045, 0.03497, 0.01525)),
        head_box=Box(center=(-0.01215, 0.00145, 0.01895), half=(0.0356, 0.047, 0.04295)),
        thigh_radius=0.011,
        shank_radius=0.0178,
        upper_arm_radius=0.02,
        forearm_radius=0.0175,
        dofs=Dofs(
            shoulder_pitch=Dof(servo=AX12, ctrlrange=(-3.92699, 3.14159)),
            shoulder_roll=None,
            elbow=Dof(servo=AX12, ctrlrange=(-3.14159, 0.0)),
            hip_yaw=Dof(servo=AX12, ctrlrange=(-0.524, 1.309), range=(-0.524, 1.309)),
            hip_roll=Dof(servo=AX12, ctrlrange=(-0.7854, 1.5708)),
            hip_pitch=Dof(servo=AX12, ctrlrange=(-2.35619, 0.7854)),
            knee=Dof(servo=AX12, ctrlrange=(0.0, 2.793)),
            ankle_pitch=Dof(servo=AX12, ctrlrange=(-1.5708, 0.7854)),
            ankle_roll=Dof(servo=AX12, ctrlrange=(-0.7854, 0.7854), range=(-0.7854, 0.7854)),
            head_yaw=Dof(servo=AX12, ctrlrange=(-1.5708, 1.5708), range=(-1.5708, 1.5708)),
            head_pitch=Dof(servo=AX12, ctrlrange=(0.0, 1.5708), range=(-2.35619, 2.35619)),
        ),
    ),
    "op3_rot": RobotParams(
        name="op3_rot",
        trunk=Link(
            pos=(0.0, 0.0, 0.0),
            mass=1.34928,
            com=(-0.01511, 0.00013, 0.09432),
            inertia=(0.00340499, 0.00296939, 0.00317331),
        ),
        hip_yaw=Link(
            pos=(-0.0001, 0.035, 0.0285),
            mass=0.01181,
            com=(-0.00157, 0.0, -0.00774),
            inertia=(1.51e-06, 4.3e-06, 4.12e-06),
        ),
        hip_roll=Link(
            pos=(-0.024, 0.0, -0.0285),
            mass=0.17886,
            com=(0.00388, 0.00028, -0.01214),
            inertia=(4.661e-05, 0.00012523, 0.00010857),
        ),
        thigh=Link(
            pos=(0.0241, 0.019, 0.0),
            mass=0.11543,
            com=(0.00059, -0.01901, -0.08408),
            inertia=(0.00010499, 9.613e-05, 2.493e-05),
        ),
        shank=Link(
            pos=(0.0, 0.0, -0.11015),
            mass=0.04015,
            com=(0.0, -0.02151, -0.055),
            inertia=(3.715e-05, 2.751e-05, 1.511e-05),
        ),
        ankle=Link(
            pos=(0.0, 0.0, -0.11),
            mass=0.17886,
            com=(-0.02022, -0.01872, 0.01214),
            inertia=(4.661e-05, 0.00012523, 0.00010857),
        ),
        foot=Link(
            pos=(-0.0241, -0.019, 0.0),
            mass=0.06934,
            com=(0.02373, 0.01037, -0.0276),
            inertia=(4.034e-05, 7.874e-05, 0.00011579),
        ),
        shoulder=Link(
            pos=(-0.0011, 0.06, 0.1395),
            mass=0.01176,
            com=(0.0, 0.00823, -0.00233),
            inertia=(1.65e-06, 3.87e-06, 3.97e-06),
        ),
        upper_arm=Link(
            pos=(0.019, 0.0285, -0.01),
            mass=0.17758,
            com=(-0.01844, 0.00032, -0.04514),
            inertia=(0.00022804, 0.00023474, 3.042e-05),
        ),
        forearm=Link(
            pos=(-0.02, 0.02017, -0.09038),
            mass=0.04127,
            com=(-0.00382, -0.01894, -0.07035),
            inertia=(6.854e-05, 6.196e-05, 1.231e-05),
        ),
        neck=Link(
            pos=(-0.0011, 0.0, 0.165),
            mass=0.01176,
            com=(0.00233, 0.0, 0.00823),
            inertia=(3.97e-06, 1.65e-06, 3.87e-06),
        ),
        head=Link(
            pos=(0.01, 0.019, 0.0285),
            mass=0.13631,
            com=(0.0023, -0.01863, 0.0277),
            inertia=(0.00010612, 8.721e-05, 4.529e-05),
        ),
        sole=(0.023, 0.0125, -0.028),
        hand=(0.00586, -0.03389, -0.14654),
        camera=(0.01, -0.019, 0.05),
        trunk_site=(-0.0001, 0.0, 0.0285),
        imu_site=(-0.0151, 0.0, 0.1035),
        trunk_box=Box(center=(-0.01685, 0.0, 0.09671), half=(0.08725, 0.06235, 0.07282)),
        foot_box=Box(center=(0.001, -6e-05, 0.014), half=(0.0635, 0.0402, 0.0165)),
        head_box=Box(center=(0.00285, -0.01897, 0.01915), half=(0.0254, 0.04704, 0.04765)),
        thigh_radius=0.01543,
        shank_radius=0.01502,
        upper_arm_radius=0.02215,
        forearm_radius=0.006,
        dofs=Dofs(
            shoulder_pitch=Dof(servo=OP3_ROT_SERVO, ctrlrange=(-3.92699, 3.14159)),
            shoulder_roll=Dof(servo=OP3_ROT_SERVO, ctrlrange=(0.0, 1.5708)),
            elbow=Dof(servo=OP3_ROT_SERVO, ctrlrange=(-3.14159, 0.0)),
            hip_yaw=Dof(servo=OP3_ROT_SERVO, ctrlrange=(-0.524, 1.309)),
            hip_roll=Dof(servo=OP3_ROT_SERVO, ctrlrange=(-1.5708, 0.7854)),
            hip_pitch=Dof(servo=OP3_ROT_SERVO, ctrlrange=(-2.35619, 0.7854)),
            knee=Dof(servo=OP3_ROT_SERVO, ctrlrange=(0.0, 2.793)),
            ankle_pitch=Dof(servo=OP3_ROT_SERVO, ctrlrange=(-1.5708, 0.7854)),
            ankle_roll=Dof(servo=OP3_ROT_SERVO, ctrlrange=(-0.7854, 0.7854)),
            head_yaw=Dof(servo=OP3_ROT_SERVO, ctrlrange=(-3.14159, 3.14159)),
            head_pitch=Dof(servo=OP3_ROT_SERVO, ctrlrange=(-3.14159, 3.14159)),
        ),
    ),
    "bez2": RobotParams(
        name="bez2",
        trunk=Link(
            pos=(0.0, 0.0, 0.0),
            mass=1.45293,
            com=(-0.03169, 0.00327, 0.14596),
            inertia=(0.0097682, 0.00667416, 0.00808618),
        ),
        hip_yaw=Link(
            pos=(0.00442, 0.04125, 0.064),
            mass=0.0393,
            com=(-0.01763, 0.0, -0.00719),
            inertia=(7e-06, 9.2e-05, 9e-05),
        ),
        hip_roll=Link(
            pos=(-0.0707, 0.0, -0.028),
            mass=0.2722,
            com=(0.04719, 0.00017, -0.01748),
            inertia=(0.000107, 0.000233, 0.000192),
        ),
        thigh=Link(
            pos=(0.06627, 0.0235, -0.036),
            mass=0.02898,
            com=(0.0, -0.02896, -0.03662),
            inertia=(3.5e-05, 2.1e-05, 1.7e-05),
        ),
        shank=Link(
            pos=(0.0, 0.0, -0.072),
            mass=0.15898,
            com=(-5e-05, -0.02377, -0.0239),
            inertia=(0.000124, 0.000107, 4.4e-05),
        ),
        ankle=Link(
            pos=(0.0, 0.0, -0.088),
            mass=0.2722,
            com=(-0.01909, -0.02333, -0.01852),
            inertia=(0.000107, 0.000233, 0.000192),
        ),
        foot=Link(
            pos=(-0.0663, -0.0235, -0.036),
            mass=0.03929,
            com=(0.05312, 0.01312, -0.01719),
            inertia=(2.6e-05, 0.000124, 0.000144),
        ),
        shoulder=Link(
            pos=(-0.00858, 0.084, 0.21725),
            mass=0.01059,
            com=(0.0, 0.00784, 0.0),
            inertia=(1e-06, 3e-06, 3e-06),
        ),
        upper_arm=Link(
            pos=(0.019, 0.0303, 0.0),
            mass=0.18636,
            com=(-0.01942, 0.0001, -0.06051),
            inertia=(0.000442, 0.000444, 3.5e-05),
        ),
        forearm=Link(
            pos=(-0.0204, 0.0188, -0.11914),
            mass=0.05985,
            com=(0.00049, -0.0197, -0.08145),
            inertia=(0.000124, 0.000119, 2.1e-05),
        ),
        neck=Link(
            pos=(-0.01158, 0.00025, 0.245),
            mass=0.00425,
            com=(0.0, 0.00124, 0.01204),
            inertia=(2e-06, 1e-06, 2e-06),
        ),
        head=Link(
            pos=(0.0, -0.0185, 0.025),
            mass=0.26434,
            com=(-0.00258, 0.01899, 0.03301),
            inertia=(0.000237, 0.000239, 0.000166),
        ),
        sole=(0.0485, 0.02, -0.028),
        hand=(0.01298, -0.03929, -0.13665),
        camera=(0.02, 0.019, 0.055),
        trunk_site=(-0.07158, 0.0, 0.0825),
        imu_site=(-0.01158, 0.0, 0.1725),
        trunk_box=Box(center=(-0.02158, 0.0, 0.155), half=(0.06, 0.07, 0.0875)),
        foot_box=Box(center=(0.00053, -0.002, 0.01504), half=(0.092, 0.045, 0.01896)),
        head_box=Box(center=(-0.00993, 0.0192, 0.02253), half=(0.03563, 0.047, 0.04753)),
        thigh_radius=0.0141,
        shank_radius=0.02079,
        upper_arm_radius=0.02075,
        forearm_radius=0.01782,
        dofs=Dofs(
            shoulder_pitch=Dof(servo=OP3_ROT_SERVO, ctrlrange=(-3.92699, 3.14159)),
            shoulder_roll=Dof(servo=OP3_ROT_SERVO, ctrlrange=(-1.5708, 0.0)),
            elbow=Dof(servo=OP3_ROT_SERVO, ctrlrange=(-3.14159, 0.0)),
            hip_yaw=Dof(servo=OP3_ROT_SERVO, ctrlrange=(-0.524, 1.309)),
            hip_roll=Dof(servo=MX64, ctrlrange=(-0.7854, 1.5708)),
            hip_pitch=Dof(servo=MX64, ctrlrange=(-2.35619, 0.7854)),
            knee=Dof(servo=MX64, ctrlrange=(0.0, 2.793)),
            ankle_pitch=Dof(servo=MX64, ctrlrange=(-1.5708, 0.7854)),
            ankle_roll=Dof(servo=MX64, ctrlrange=(-0.7854, 0.7854)),
            head_yaw=Dof(servo=OP3_ROT_SERVO, ctrlrange=(-1.5708, 1.5708)),
            head_pitch=Dof(servo=OP3_ROT_SERVO, ctrlrange=(0.0, 1.5708)),
        ),
    ),
    "bez3": RobotParams(
        name="bez3",
        trunk=Link(
            pos=(0.0, 0.0, 0.0),
            mass=0.1002,
            com=(-0.00457, -0.00189, 0.12825),
            inertia=(0.00093205, 0.00042477, 0.00074823),
        ),
        hip_yaw=Link(
            pos=(0.0005, 0.0545, 0.03534),
            mass=0.019,
            com=(-0.00066, 0.0, -0.02114),
            inertia=(9e-06, 1.8e-05, 1.4e-05),
        ),
        hip_roll=Link(
            pos=(-0.03, 0.0, -0.03534),
            mass=0.42305,
            com=(-0.00458, -0.00042, -0.01946),
            inertia=(0.0002687, 0.00074222, 0.00063881),
        ),
        thigh=Link(
            pos=(0.0295, 0.0379, 0.0),
            mass=0.04699,
            com=(0.00355, -0.03729, -0.06739),
            inertia=(0.000144, 8.9e-05, 6.9e-05),
        ),
        shank=Link(
            pos=(0.0, 0.0, -0.124),
            mass=0.23422,
            com=(-1e-05, -0.0388, -0.02877),
            inertia=(0.00036896, 0.00028795, 0.00012002),
        ),
        ankle=Link(
            pos=(-5e-05, 0.0016, -0.1399),
            mass=0.42305,
            com=(-0.03408, -0.03901, 0.01947),
            inertia=(0.00026858, 0.00074222, 0.00063869),
        ),
        foot=Link(
            pos=(-0.0295, -0.039, 0.0),
            mass=0.12354,
            com=(0.03566, 0.00794, -0.02515),
            inertia=(9.5e-05, 0.00032, 0.000351),
        ),
        shoulder=Link(
            pos=(-0.016, 0.11029, 0.16223),
            mass=0.13263,
            com=(0.0, 0.02218, -0.04567),
            inertia=(0.0001891, 0.00017851, 1.858e-05),
        ),
        upper_arm=Link(pos=(0.0, 0.0, 0.0), mass=0.0, com=(0.0, 0.0, 0.0), inertia=(0.0, 0.0, 0.0)),
        forearm=Link(
            pos=(0.0, 0.0, -0.0703),
            mass=0.04304,
            com=(-0.01827, 0.01867, -0.03745),
            inertia=(0.00010245, 9.755e-05, 2.088e-05),
        ),
        neck=Link(
            pos=(-0.00465, 0.0, 0.2426),
            mass=0.02411,
            com=(0.0, -0.00358, 0.01779),
            inertia=(1.657e-05, 9.82e-06, 1.175e-05),
        ),
        head=Link(
            pos=(0.0, -0.01939, 0.03661),
            mass=0.16269,
            com=(0.02196, 0.02263, 0.02371),
            inertia=(0.00012463, 0.00013628, 0.00010521),
        ),
        sole=(0.03, 0.0, -0.033),
        hand=(-0.04, 0.05, -0.214),
        camera=(0.0537, 0.02288, 0.048),
        trunk_site=(-0.055, 0.0, 0.04873),
        imu_site=(0.005, 0.0, 0.12373),
        trunk_box=Box(center=(-0.00172, 0.0, 0.13804), half=(0.06228, 0.092, 0.101)),
        foot_box=Box(center=(-0.00316, 0.002, 0.01408), half=(0.08516, 0.052, 0.02242)),
        head_box=Box(center=(0.01702, 0.0228, 0.01116), half=(0.03768, 0.04942, 0.05134)),
        thigh_radius=0.043,
        shank_radius=0.02036,
        upper_arm_radius=0.01429,
        forearm_radius=0.006,
        dofs=Dofs(
            shoulder_pitch=Dof(servo=MX64_BEZ3, ctrlrange=(-3.92699, 3.14159), ctrllimited=False),
            shoulder_roll=None,
            elbow=Dof(servo=MX64_BEZ3, ctrlrange=(-3.14159, 0.0), ctrllimited=False),
            hip_yaw=Dof(servo=MX64_BEZ3, ctrlrange=(-1.51, 1.51), ctrllimited=False),
            hip_roll=Dof(servo=MX64_BEZ3, ctrlrange=(-0.534, 0.723), ctrllimited=False),
            hip_pitch=Dof(servo=MX64_BEZ3, ctrlrange=(-2.23, 0.66), ctrllimited=False),
            knee=Dof(servo=MX64_BEZ3, ctrlrange=(-0.34, 1.2), ctrllimited=False),
            ankle_pitch=Dof(servo=MX64_BEZ3, ctrlrange=(-1.23, 0.3), ctrllimited=False),
            ankle_roll=Dof(servo=MX64_BEZ3, ctrlrange=(-0.251, 0.251), ctrllimited=False),
            head_yaw=Dof(servo=MX64_BEZ3, ctrlrange=(-1.57, 1.57), ctrllimited=False),
            head_pitch=Dof(servo=MX64_BEZ3, ctrlrange=(0.0, 1.57), ctrllimited=False),
        ),
    ),
    "sigmaban": RobotParams(
        name="sigmaban",
        trunk=Link(
            pos=(0.0, 0.0, 0.0),
            mass=3.27516,
            com=(-0.00182, 7e-05, 0.13175),
            inertia=(0.01993863, 0.01885415, 0.01264962),
        ),
        hip_yaw=Link(
            pos=(0.0, 0.0464, 0.04),
            mass=0.06301,
            com=(0.0051, 0.0, -0.00985),
            inertia=(2.027e-05, 4.243e-05, 3.526e-05),
        ),
        hip_roll=Link(
            pos=(-0.0234, 0.0, -0.04),
            mass=0.3971,
            com=(0.00383, -0.00053, -0.0154),
            inertia=(0.00018179, 0.00042858, 0.00037079),
        ),
        thigh=Link(
            pos=(0.0234, 0.0295, 0.0),
            mass=0.26847,
            com=(-3e-05, -0.02962, -0.10062),
            inertia=(0.00053926, 0.00046182, 0.00012289),
        ),
        shank=Link(
            pos=(0.0, -0.001, -0.14),
            mass=0.11308,
            com=(-0.00296, -0.02684, -0.06314),
            inertia=(0.00035181, 0.00027164, 0.00010392),
        ),
        ankle=Link(
            pos=(0.0, 0.0, -0.14),
            mass=0.3971,
            com=(-0.01957, -0.02903, 0.0154),
            inertia=(0.00018179, 0.00042862, 0.00037083),
        ),
        foot=Link(
            pos=(-0.0234, -0.0285, 0.0),
            mass=0.29472,
            com=(0.0463, 0.00459, -0.03729),
            inertia=(0.00028792, 0.00078752, 0.00100674),
        ),
        shoulder=Link(
            pos=(0.025, 0.0795, 0.225),
            mass=0.0751,
            com=(0.0, 0.0214, -0.00365),
            inertia=(3.358e-05, 4.558e-05, 5.686e-05),
        ),
        upper_arm=Link(
            pos=(0.0235, 0.03, -0.03),
            mass=0.2435,
            com=(-0.02688, 0.01386, -0.0504),
            inertia=(0.00075206, 0.00072191, 0.00013303),
        ),
        forearm=Link(
            pos=(-0.0025, 0.05945, -0.13108),
            mass=0.25685,
            com=(-8e-05, -0.00822, -0.05986),
            inertia=(0.00093724, 0.00089137, 0.00018628),
        ),
        neck=Link(
            pos=(0.03, 0.0, 0.2415),
            mass=0.05448,
            com=(0.0, 0.0, 0.02063),
            inertia=(5.17e-05, 3.058e-05, 2.985e-05),
        ),
        head=Link(
            pos=(0.0, 0.0235, 0.0583),
            mass=0.25727,
            com=(0.00014, -0.02338, 0.00398),
            inertia=(0.00025168, 0.00024599, 0.0001058),
        ),
        sole=(0.03617, 0.003, -0.0615),
        hand=(0.04, 0.00705, -0.1944),
        camera=(0.02493, -0.0235, 0.0335),
        trunk_site=(0.0575, 0.0, 0.0635),
        imu_site=(-0.00339, 0.0, 0.061),
        trunk_box=Box(center=(-0.003, 0.0, 0.1538), half=(0.063, 0.0655, 0.0913)),
        foot_box=Box(center=(0.0025, 0.0025, 0.01387), half=(0.0788, 0.046, 0.01387)),
        head_box=Box(center=(0.00325, -0.02375, 0.00085), half=(0.04405, 0.02675, 0.05915)),
        thigh_radius=0.0201,
        shank_radius=0.02021,
        upper_arm_radius=0.0245,
        forearm_radius=0.04,
        dofs=Dofs(
            shoulder_pitch=Dof(servo=MX64, ctrlrange=(-2.18166, 2.18166)),
            shoulder_roll=Dof(servo=MX64, ctrlrange=(-1.309, 0.2618)),
            elbow=Dof(servo=MX64, ctrlrange=(-2.79253, 0.2618), axis=(0.0, 0.9659, 0.2588)),
            hip_yaw=Dof(servo=MX64, ctrlrange=(-1.0472, 1.0472)),
            hip_roll=Dof(servo=MX106, ctrlrange=(-0.5236, 0.61086)),
            hip_pitch=Dof(servo=MX106, ctrlrange=(-1.5708, 0.67)),
            knee=Dof(servo=MX106, ctrlrange=(0.0, 2.26893)),
            ankle_pitch=Dof(servo=MX106, ctrlrange=(-1.309, 1.309)),
            ankle_roll=Dof(servo=MX106, ctrlrange=(-0.7854, 0.7854)),
            head_yaw=Dof(servo=MX64, ctrlrange=(-2.0944, 2.0944)),
            head_pitch=Dof(servo=MX64, ctrlrange=(-0.7854, 1.5708)),
        ),
    ),
    "wolfgang": RobotParams(
        name="wolfgang",
        trunk=Link(
            pos=(0.0, 0.0, 0.0),
            mass=2.0839,
            com=(-0.02874, -0.00288, 0.15095),
            inertia=(0.01838964, 0.01587725, 0.00780317),
        ),
        hip_yaw=Link(
            pos=(-0.0231, 0.05475, 0.0414),
            mass=0.06897,
            com=(0.0, 0.0, -0.01031),
            inertia=(2.19e-05, 0.00011052, 0.00010714),
        ),
        hip_roll=Link(
            pos=(-0.046, 0.0, -0.0414),
            mass=0.31981,
            com=(0.04864, 0.0, -0.01553),
            inertia=(0.00012133, 0.00026867, 0.0002681),
        ),
        thigh=Link(
            pos=(0.0691, -0.026, 0.0),
            mass=0.24231,
            com=(-0.01861, 0.02633, -0.13174),
            inertia=(0.00049339, 0.00045459, 0.00012255),
        ),
        shank=Link(
            pos=(-0.03372, 0.049, -0.16545),
            mass=0.08806,
            com=(0.00678, -0.01886, -0.06135),
            inertia=(0.00028493, 0.00023893, 7.619e-05),
        ),
        ankle=Link(
            pos=(0.01478, -0.05046, -0.16937),
            mass=0.31981,
            com=(-0.02025, 0.02601, 0.01581),
            inertia=(0.00011694, 0.00027281, 0.00026826),
        ),
        foot=Link(
            pos=(-0.06911, 0.02595, 0.00101),
            mass=0.27488,
            com=(0.0905, 0.01215, -0.0315),
            inertia=(0.00033167, 0.0009416, 0.00122358),
        ),
        shoulder=Link(
            pos=(-0.0246, 0.07625, 0.2449),
            mass=0.04145,
            com=(0.01354, 0.0284, 0.0),
            inertia=(1.855e-05, 2.766e-05, 3.496e-05),
        ),
        upper_arm=Link(
            pos=(0.01695, 0.042, 0.0),
            mass=0.2285,
            com=(-0.02392, 0.00497, -0.0322),
            inertia=(0.00037113, 0.00023983, 0.00018111),
        ),
        forearm=Link(
            pos=(-0.0235, -0.00221, -0.14597),
            mass=0.20777,
            com=(-0.00044, 0.03233, -0.05631),
            inertia=(0.001088, 0.00107816, 0.00011163),
        ),
        neck=Link(
            pos=(-0.0326, -0.00025, 0.2759),
            mass=0.14823,
            com=(0.01869, 8e-05, 0.02201),
            inertia=(3.894e-05, 5.763e-05, 6.254e-05),
        ),
        head=Link(
            pos=(0.036, -0.0235, 0.024),
            mass=0.30136,
            com=(0.00041, 0.02006, 0.06749),
            inertia=(0.00034426, 0.0004219, 0.00033371),
        ),
        sole=(0.07924, 0.02002, -0.05069),
        hand=(-0.032, 0.07575, -0.2168),
        camera=(0.0437, 0.0235, 0.0795),
        trunk_site=(-0.0231, -0.00025, 0.0414),
        imu_site=(-0.0231, -0.00025, 0.1914),
        trunk_box=Box(center=(-0.0251, 0.0, 0.1594), half=(0.098, 0.07468, 0.115)),
        foot_box=Box(center=(0.00621, -0.00498, 0.02165), half=(0.0995, 0.05306, 0.0237)),
        head_box=Box(center=(0.00078, 0.017, 0.04), half=(0.0635, 0.0365, 0.065)),
        thigh_radius=0.02444,
        shank_radius=0.02444,
        upper_arm_radius=0.03195,
        forearm_radius=0.03736,
        dofs=Dofs(
            shoulder_pitch=Dof(servo=MX64_14, ctrlrange=(-3.14159, 3.14159)),
            shoulder_roll=Dof(servo=MX64_14, ctrlrange=(-3.1416, 0.33)),
            elbow=Dof(servo=MX64_14, ctrlrange=(-3.14159, 0.0), axis=(0.0, 0.9888, 0.1494)),
            hip_yaw=Dof(servo=MX106_14, ctrlrange=(-0.524, 1.309), range=(-1.5708, 1.5708)),
            hip_roll=Dof(servo=MX106_14, ctrlrange=(-0.7854, 1.5708), range=(-1.6, 1.9)),
            hip_pitch=Dof(servo=MX106_14, ctrlrange=(-2.77, 0.79)),
            knee=Dof(servo=XH540, ctrlrange=(-0.2, 2.8)),
            ankle_pitch=Dof(servo=MX106_14, ctrlrange=(-1.42, 0.37)),
            ankle_roll=Dof(
                servo=MX106_14,
                ctrlrange=(-0.7854, 0.7854),
                axis=(0.9999, 0.0007, -0.0148),
                range=(-1.4, 1.58),
            ),
            head_yaw=Dof(servo=MX64_14, ctrlrange=(-1.5708, 1.5708), range=(-2.35619, 2.35619)),
            head_pitch=Dof(servo=MX64_14, ctrlrange=(-1.5708, 0.0), range=(-1.24, 1.923)),
        ),
    ),
    "nugus": RobotParams(
        name="nugus",
        trunk=Link(
            pos=(0.0, 0.0, 0.0),
            mass=1.83264,
            com=(-0.0231, -8e-05, 0.14435),
            inertia=(0.0154924, 0.00592676, 0.0131549),
        ),
        hip_yaw=Link(
            pos=(-0.02213, 0.055, 0.0545),
            mass=0.0594,
            com=(-0.00218, -0.00895, -0.02476),
            inertia=(0.00011863, 5.241e-05, 0.00010364),
        ),
        hip_roll=Link(
            pos=(0.02213, 0.0, -0.0545),
            mass=0.39595,
            com=(-0.02171, -0.00069, -0.01573),
            inertia=(0.00012779, 0.00037581, 0.0003143),
        ),
        thigh=Link(
            pos=(0.0, 0.0, 0.0),
            mass=0.31358,
            com=(-0.06798, 0.00031, -0.13345),
            inertia=(0.00155533, 0.00160067, 0.00033083),
        ),
        shank=Link(
            pos=(-0.09675, 8e-05, -0.19062),
            mass=0.0893,
            com=(-0.02369, 2e-05, -0.09733),
            inertia=(0.00039637, 0.0003363, 0.00010271),
        ),
        ankle=Link(
            pos=(-0.03978, 3e-05, -0.19621),
            mass=0.32999,
            com=(-0.01841, 0.00053, 0.01979),
            inertia=(0.0001621, 0.00026568, 0.0002615),
        ),
        foot=Link(
            pos=(0.0, 0.0, 0.0),
            mass=0.24557,
            com=(0.0277, 0.00796, -0.03094),
            inertia=(0.00037207, 0.00108385, 0.00130716),
        ),
        shoulder=Link(
            pos=(-0.02213, 0.077, 0.23175),
            mass=0.08455,
            com=(4e-05, 0.02874, -0.00253),
            inertia=(7.303e-05, 9.337e-05, 9.742e-05),
        ),
        upper_arm=Link(
            pos=(2e-05, 0.04792, -0.00996),
            mass=0.29922,
            com=(5e-05, 0.0073, -0.04532),
            inertia=(0.00098519, 0.00059716, 0.00061774),
        ),
        forearm=Link(
            pos=(0.02707, 0.02373, -0.15568),
            mass=0.28734,
            com=(0.00065, 0.00777, -0.0504),
            inertia=(0.00077839, 0.00112638, 0.00056802),
        ),
        neck=Link(
            pos=(-0.02213, 0.0, 0.471),
            mass=0.16501,
            com=(-0.00776, 0.00012, -0.17534),
            inertia=(6.784e-05, 5.663e-05, 3.851e-05),
        ),
        head=Link(
            pos=(-0.00776, 0.00026, -0.16015),
            mass=0.4735,
            com=(0.01032, -0.0001, 0.06656),
            inertia=(0.0014533, 0.00107445, 0.0019685),
        ),
        sole=(0.01324, -1e-05, -0.03534),
        hand=(0.00905, 0.01914, -0.22445),
        camera=(0.0, 0.0, 0.06),
        trunk_site=(-0.02213, 0.0, 0.1445),
        imu_site=(-0.02213, 0.0, 0.0545),
        trunk_box=Box(center=(-0.02413, 0.0, 0.16307), half=(0.06975, 0.08092, 0.1309)),
        foot_box=Box(center=(0.00116, 0.01278, 0.015), half=(0.10792, 0.06388, 0.021)),
        head_box=Box(center=(0.00433, -0.00021, 0.04911), half=(0.07782, 0.0789, 0.09794)),
        thigh_radius=0.03651,
        shank_radius=0.03524,
        upper_arm_radius=0.04,
        forearm_radius=0.03408,
        dofs=Dofs(
            shoulder_pitch=Dof(servo=MX64_14, ctrlrange=(-3.14159, 3.14159)),
            shoulder_roll=Dof(servo=MX64_14, ctrlrange=(-3.1416, 0.0)),
            elbow=Dof(servo=MX64_14, ctrlrange=(-3.14159, 0.0), axis=(-0.0001, 0.9885, 0.151)),
            hip_yaw=Dof(servo=MX106_14, ctrlrange=(-1.309, 0.524)),
            hip_roll=Dof(servo=MX106_14, ctrlrange=(-0.7854, 1.5708)),
            hip_pitch=Dof(servo=MX106_14, ctrlrange=(-2.77, 0.79)),
            knee=Dof(servo=XH540, ctrlrange=(-0.2, 2.8)),
            ankle_pitch=Dof(servo=MX106_14, ctrlrange=(-1.42, 0.37)),
            ankle_roll=Dof(servo=MX106_14, ctrlrange=(-0.7854, 0.7854), axis=(0.9801, -0.0008, -0.1987)),
            head_yaw=Dof(servo=MX64_14, ctrlrange=(-1.5708, 1.5708)),
            head_pitch=Dof(servo=MX64_14, ctrlrange=(0.0, 1.5708)),
        ),
        sole_pitch=0.2,
    ),
}


# Revised built-in models: (robot, revision) -> params. Revision 1 of every robot is BUILTIN_PARAMS,
# which stays as it is (the sampler blends it); newer task versions name the revisions they use.
#
# bez2 revision 2 adds the hip-yaw bracket (upstream's hip_side body), which revision 1 lacks, so a
# fallen bez2 rests on its hips rather than on the trunk box. The capsule is measured from the convex
# hull of the upstream hip_side mesh in the hip-yaw frame (x -84..40 mm, y +-13 mm, z -42..0 mm): its
# axis runs along x at mid height, its radius is half the hull's height.
BUILTIN_REVISIONS: dict[tuple[str, int], RobotParams] = {
    ("bez2", 2): replace(
        BUILTIN_PARAMS["bez2"],
        hip_yaw_capsule=Capsule(start=(-0.075, 0.0, -0.021), end=(0.031, 0.0, -0.021), radius=0.021),
    ),
}
