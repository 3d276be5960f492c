"""The iCub's joint map for crawling: joint names, limb order, crawl posture, force caps, load links.

Everything here is data about the robot model (icub-models 3.2.0,
``iCubGazeboV2_5``), shared by the simulator core and the CPG gait. No ROS,
no PyBullet.

Sources: the posture starts from the RobotCub crawling demo
(serena-ivaldi/iCub_crawling, Degallier's CPG code: arm −1.2, 0.35, 0.26,
0.42; leg 1.4, 0.4, 0, −2.0; torso 0, 0, −0.15) and was retuned for this
model in PyBullet (see CRAWL_POSTURE).
"""
from typing import Dict, List, Tuple

# Limb order of the CPG network (thesis Fig. 3.1; Righetti & Ijspeert):
# left arm, right arm, left leg, right leg.
LIMBS: Tuple[str, ...] = ('LA', 'RA', 'LL', 'RL')

TORSO = ('torso_yaw', 'torso_roll', 'torso_pitch')
NECK = ('neck_pitch', 'neck_roll', 'neck_yaw')
ARM = ('shoulder_pitch', 'shoulder_roll', 'shoulder_yaw', 'elbow',
       'wrist_prosup', 'wrist_pitch', 'wrist_yaw')
LEG = ('hip_pitch', 'hip_roll', 'hip_yaw', 'knee', 'ankle_pitch', 'ankle_roll')

#: Every actuated (revolute) joint of the model, in a fixed order.
JOINTS: Tuple[str, ...] = (
    TORSO + NECK
    + tuple(f'l_{j}' for j in ARM) + tuple(f'r_{j}' for j in ARM)
    + tuple(f'l_{j}' for j in LEG) + tuple(f'r_{j}' for j in LEG))

#: The joint each limb's rhythmic unit drives (the RobotCub demo's choice).
RHYTHMIC_JOINT = {'LA': 'l_shoulder_pitch', 'RA': 'r_shoulder_pitch',
                  'LL': 'l_hip_pitch', 'RL': 'r_hip_pitch'}

#: Crawl posture (rad): the discrete units' goals g_i (eq. 3.1–3.3) and the
#: set-points of every joint that does not oscillate: a supported hands-and-knees
#: stance with the trunk about 11° head-up.
#: Solved for this model (icub-models 3.2.0) by forward kinematics in PyBullet,
#: then checked by settling (2 s) and crawling (sources in docs/crawl.md):
#: - arms: under and slightly ahead of the shoulders (palm centre 0.12 m ahead),
#:   the palm's box (sim.world.PALM_BOXES) flat on the floor, fingers forward,
#:   thumb inwards; every joint at least 0.12 rad inside its limits, the wrist
#:   pitch 0.3 rad (room for the levelling of WRIST_LEVELLING). The wrist pitch
#:   is then turned 0.1 rad further up: the hand rests on the heel of its palm,
#:   under the wrist, instead of the motor pressing the fingers into the floor
#:   at its 5 N·m cap. Last, the arms are set 0.157 rad further forward, the
#:   wrists following by WRIST_LEVELLING (shoulder pitch −1.26 → −1.417): at the
#:   back end of the sweep the wrist would otherwise run out of range, the palm
#:   roll onto its fingers and the wrist ride its cap 9-13 % of the time;
#: - legs: thighs under the hips, the shanks' knee end on the floor and the
#:   shank rising towards the foot, so the feet stay about 5 cm off the floor
#:   through the whole swing of the hip (knee −2.0, 0.16 rad inside its limit).
#: The RobotCub demo's values (arm −1.2, 0.35, 0.26, 0.42; leg 1.4, 0.4, 0,
#: −2.0) were the starting point: on this model they leave the palms sideways
#: (the hand lands on a fingertip) and the trunk 17° head-up.
CRAWL_POSTURE: Dict[str, float] = {
    'torso_yaw': 0.0, 'torso_roll': 0.0, 'torso_pitch': 0.0,
    'neck_pitch': 0.3, 'neck_roll': 0.0, 'neck_yaw': 0.0,
    **{f'{s}_{j}': q for s in 'lr' for j, q in (
        ('shoulder_pitch', -1.417), ('shoulder_roll', 0.67), ('shoulder_yaw', 0.88), ('elbow', 0.70),
        ('wrist_prosup', 0.861), ('wrist_pitch', -1.029), ('wrist_yaw', -0.27))},
    **{f'{s}_{j}': q for s in 'lr' for j, q in (
        ('hip_pitch', 1.37), ('hip_roll', 0.31), ('hip_yaw', -0.10), ('knee', -2.0),
        ('ankle_pitch', 0.17), ('ankle_roll', 0.06))},
}

#: Joint position limits (rad) of the model's URDF (icub-models 3.2.0), in JOINTS
#: order; test_world checks them against the loaded model.
JOINT_LIMITS: Dict[str, Tuple[float, float]] = {
    'torso_yaw': (-0.8727, 0.8727), 'torso_roll': (-0.5236, 0.5236), 'torso_pitch': (-0.3491, 1.2217),
    'neck_pitch': (-0.6981, 0.3840), 'neck_roll': (-0.3491, 0.3491), 'neck_yaw': (-0.8727, 0.8727),
    **{f'{s}_{j}': r for s in 'lr' for j, r in (
        ('shoulder_pitch', (-1.6668, 0.1745)), ('shoulder_roll', (0.0, 2.8065)),
        ('shoulder_yaw', (-0.6458, 1.3963)), ('elbow', (0.2618, 1.8500)),
        ('wrist_prosup', (-1.0472, 1.0472)), ('wrist_pitch', (-1.3963, 0.4363)),
        ('wrist_yaw', (-0.3491, 0.4363)))},
    **{f'{s}_{j}': r for s in 'lr' for j, r in (
        ('hip_pitch', (-0.7854, 2.3387)), ('hip_roll', (-0.3491, 2.0944)), ('hip_yaw', (-1.3963, 1.3963)),
        ('knee', (-2.1642, 0.0698)), ('ankle_pitch', (-0.6109, 0.6109)), ('ankle_roll', (-0.4363, 0.4363)))},
}

#: The gait's commands stay at least this far (rad) inside every joint limit. The arms' sweep
#: comes closest: with the couplings its forward excursion is about 1.5 √m, to within 0.025 rad
#: of the shoulder pitch's −1.667 (test_cpg checks every gait and turn state).
LIMIT_MARGIN = 0.02

#: Wrist levelling: wrist joint change per rad of shoulder-pitch change from the
#: posture, so the palm keeps its orientation while the arm sweeps (without it
#: the palm tilts 11° each way at a 0.2 rad sweep and the wrist rides its cap).
#: The least-norm wrist motion cancelling the palm's tilt about both horizontal
#: axes, from the Jacobian of the hand's orientation at CRAWL_POSTURE (finite
#: differences in PyBullet; test_world checks the palm stays level). Where the
#: wrist's range ends (LIMIT_MARGIN inside it) the levelling stops short.
WRIST_LEVELLING: Dict[str, float] = {'wrist_prosup': 0.186, 'wrist_pitch': -0.962}

#: Motor torque caps (N·m). Legs: the URDF's own effort limits (icub-models
#: 3.2.0: 55.5 hip pitch, 37 elsewhere). Torso, arms and neck: the URDF has
#: 50000 placeholders; these caps are assumptions of the order of the iCub's
#: harmonic-drive joints, not datasheet values: 40 torso, 30 shoulder pitch and
#: roll, 15 shoulder yaw, 20 elbow, 5 for the tendon-driven wrist and the neck.
FORCE_LIMITS: Dict[str, float] = {
    'torso_yaw': 40.0, 'torso_roll': 40.0, 'torso_pitch': 40.0,
    'neck_pitch': 5.0, 'neck_roll': 5.0, 'neck_yaw': 5.0,
    **{f'{s}_{j}': f for s in 'lr' for j, f in (
        ('shoulder_pitch', 30.0), ('shoulder_roll', 30.0), ('shoulder_yaw', 15.0),
        ('elbow', 20.0), ('wrist_prosup', 5.0), ('wrist_pitch', 5.0), ('wrist_yaw', 5.0))},
    **{f'{s}_{j}': f for s in 'lr' for j, f in (
        ('hip_pitch', 55.5), ('hip_roll', 37.0), ('hip_yaw', 37.0), ('knee', 37.0),
        ('ankle_pitch', 37.0), ('ankle_roll', 37.0))},
}

#: Joint speed limits (rad/s), enforced by the simulator's motors. Legs: the
#: URDF's (5.1 hip pitch, 7.64 elsewhere). Torso, arms and neck: the URDF has
#: 50000 placeholders; 4 rad/s (230°/s) is assumed, below the legs' values.
VELOCITY_LIMITS: Dict[str, float] = {
    **{j: 4.0 for j in TORSO + NECK},
    **{f'{s}_{j}': 4.0 for s in 'lr' for j in ARM},
    **{f'{s}_{j}': v for s in 'lr' for j, v in (
        ('hip_pitch', 5.1), ('hip_roll', 7.64), ('hip_yaw', 7.64), ('knee', 7.64),
        ('ankle_pitch', 7.64), ('ankle_roll', 7.64))},
}

#: Load sensors: sensor name -> the model link whose ground contact it measures.
#: There is no knee link: the shank (lower leg) touches the ground when crawling.
LOAD_LINKS: Dict[str, str] = {'l_hand': 'l_hand', 'r_hand': 'r_hand',
                              'l_knee': 'l_lower_leg', 'r_knee': 'r_lower_leg'}
#: The load sensor under each limb, in LIMBS order.
LIMB_LOAD: Tuple[str, ...] = ('l_hand', 'r_hand', 'l_knee', 'r_knee')


def posture(overrides: Dict[str, float] = None) -> List[float]:
    """Return the crawl posture as a list in JOINTS order, with optional per-joint overrides."""
    values = dict(CRAWL_POSTURE)
    values.update(overrides or {})
    return [values[name] for name in JOINTS]


#: The joint that moves each limb sideways (abduction > 0): swept while turning.
LATERAL_JOINT = {'LA': 'l_shoulder_roll', 'RA': 'r_shoulder_roll', 'LL': 'l_hip_roll', 'RL': 'r_hip_roll'}

#: +1 when the rhythmic joint's angle decreases during stance (limb moving
#: backward under the body), −1 when it increases. Leg: hip flexion shrinks as
#: the trunk passes over the knee. Arm: shoulder pitch grows from −1.2 towards 0.
STANCE_SIGN: Dict[str, float] = {'LA': -1.0, 'RA': -1.0, 'LL': 1.0, 'RL': 1.0}

#: Joints that lift a limb during its swing: limb -> (joint, GaitParams attribute holding the amount).
#: Elbow flexion grows positive; knee flexion grows negative; hip roll abducts positive.
SWING_LIFT: Dict[str, Tuple[Tuple[str, str], ...]] = {
    'LA': (('l_elbow', 'elbow_lift'),), 'RA': (('r_elbow', 'elbow_lift'),),
    'LL': (('l_knee', 'knee_lift'), ('l_hip_roll', 'hip_roll_lift')),
    'RL': (('r_knee', 'knee_lift'), ('r_hip_roll', 'hip_roll_lift')),
}
