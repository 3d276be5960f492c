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
#: set-points of every joint that does not oscillate.
#: Retuned from the RobotCub demo values (arm −1.2, 0.35, 0.26, 0.42; leg 1.4,
#: 0.4, 0, −2.0) for this model in PyBullet, by a settle-and-measure sweep:
#: with the demo's knee −2.0 and ankle 0 the feet, not the shanks, carry the
#: legs; knee −2.15 (near its −2.16 limit) and ankle 0.3 put the shanks on
#: the ground; shoulder pitch −1.5 with elbow 0.7 gives a trunk about 16°
#: head-up (a horizontal trunk leaves the arms no room to swing) with both
#: hands and both shanks loaded (about 37 N per hand, 125 N per knee); hip
#: roll 0.3 (knees apart) came out of a random search of 40 gaits (30 s each)
#: as the stable one: with 0.15 the trot rolls over within a minute.
CRAWL_POSTURE: Dict[str, float] = {
    'torso_yaw': 0.0, 'torso_roll': 0.0, 'torso_pitch': 0.0,
    'neck_pitch': 0.3, 'neck_roll': 0.0, 'neck_yaw': 0.0,
    'l_shoulder_pitch': -1.5, 'l_shoulder_roll': 0.35, 'l_shoulder_yaw': 0.26, 'l_elbow': 0.7,
    'l_wrist_prosup': 0.0, 'l_wrist_pitch': 0.0, 'l_wrist_yaw': 0.0,
    'r_shoulder_pitch': -1.5, 'r_shoulder_roll': 0.35, 'r_shoulder_yaw': 0.26, 'r_elbow': 0.7,
    'r_wrist_prosup': 0.0, 'r_wrist_pitch': 0.0, 'r_wrist_yaw': 0.0,
    'l_hip_pitch': 1.4, 'l_hip_roll': 0.3, 'l_hip_yaw': 0.0, 'l_knee': -2.15,
    'l_ankle_pitch': 0.3, 'l_ankle_roll': 0.0,
    'r_hip_pitch': 1.4, 'r_hip_roll': 0.3, 'r_hip_yaw': 0.0, 'r_knee': -2.15,
    'r_ankle_pitch': 0.3, 'r_ankle_roll': 0.0,
}

#: Motor force caps (N·m). The URDF gives 50000 placeholders for the torso,
#: arms and neck; these are of the order of the real iCub's joint torques.
#: Legs keep the URDF's own limits (55.5 hip pitch, 37 elsewhere).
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

#: Load sensors: sensor name -> the model link whose ground contact it measures.
#: There is no knee link: the shank (lower leg) touches the ground when crawling.
LOAD_LINKS: Dict[str, str] = {'l_hand': 'l_hand', 'r_hand': 'r_hand',
                              'l_knee': 'l_lower_leg', 'r_knee': 'r_lower_leg'}
#: The load sensor under each limb, in LIMBS order.
LIMB_LOAD: Tuple[str, ...] = ('l_hand', 'r_hand', 'l_knee', 'r_knee')


def posture(overrides: Dict[str, float] = None) -> List[float]:
    """The crawl posture as a list in JOINTS order, with optional per-joint overrides."""
    values = dict(CRAWL_POSTURE)
    values.update(overrides or {})
    return [values[name] for name in JOINTS]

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
