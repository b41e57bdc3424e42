"""UR10 data for the planar flexible-joint model (shoulder, elbow, wrist-1 in the vertical plane).

Sources
-------
* Link lengths and masses: Universal Robots, "Parameters for calculations of kinematics and
  dynamics" (UR support article, UR10 / CB3 DH table): ``d1 = 0.1273``, ``a2 = -0.612``,
  ``a3 = -0.5723``, ``d4 = 0.163941``, ``d5 = 0.1157``, ``d6 = 0.0922`` m; masses
  ``7.1, 12.7, 4.27, 2.0, 2.0, 0.365`` kg. (The CB3 manual differs at the mm level; ROS
  ``ur_description`` lists other masses; the UR support article is used.)
* Centres of mass: the same UR page lists the upper-arm centre of mass 0.38 m and the forearm
  centre of mass 0.24 m from their proximal joints (ROS ``ur_description`` / robotics-toolbox
  agree within a few cm).
* Link inertias are *not* published; they are set explicitly here as slender rods about their
  centre of mass, ``I = m L^2 / 12`` (one public model silently leaves them zero).

Planar simplification
---------------------
The base joint (link 1, 7.1 kg) does not move in the vertical plane and carries no flexible mode
of interest, so it is ground. Wrist-2 and wrist-3 are held; their links (2.0 + 2.0 + 0.365 kg),
the unit's housing and the actuator magnets form one rigid "wrist" body from wrist-1 to the
flange of length ``d5 + d6`` (the in-plane distance wrist-1 -> flange when the tool points
down). The lateral offset ``d4`` is out of the plane and ignored.
"""

from __future__ import annotations

__all__ = [
    "D1_M",
    "L_UPPER_M",
    "L_FORE_M",
    "L_WRIST_M",
    "M_UPPER_KG",
    "M_FORE_KG",
    "M_WRIST_KG",
    "M_HOUSING_KG",
    "C_UPPER_M",
    "C_FORE_M",
    "C_WRIST_M",
    "I_UPPER_KG_M2",
    "I_FORE_KG_M2",
    "I_WRIST_KG_M2",
    "GRAVITY_M_PER_S2",
    "MOTOR_INERTIA_KG_M2",
]

GRAVITY_M_PER_S2 = 9.81

#: shoulder height above the base [m] (UR DH d1)
D1_M = 0.1273
#: upper arm, shoulder -> elbow [m] (|a2|)
L_UPPER_M = 0.612
#: forearm, elbow -> wrist-1 [m] (|a3|)
L_FORE_M = 0.5723
#: wrist-1 -> flange in the plane [m] (d5 + d6)
L_WRIST_M = 0.1157 + 0.0922

M_UPPER_KG = 12.7
M_FORE_KG = 4.27
#: wrist 2 + wrist 3 + flange link (UR page: 2.0 + 2.0 + 0.365 kg) lumped
M_WRIST_KG = 2.0 + 2.0 + 0.365
#: housing of the stabilization unit with actuator coils and sensors (*chosen*)
M_HOUSING_KG = 0.8

#: centre of mass of the upper arm from the shoulder [m] (UR page: 0.38)
C_UPPER_M = 0.38
#: centre of mass of the forearm from the elbow [m] (UR page: 0.24)
C_FORE_M = 0.24
#: centre of mass of the wrist body (wrist links + housing) from wrist-1 [m] (*chosen*)
C_WRIST_M = 0.12

#: slender-rod inertias about the centre of mass, I = m L^2 / 12 [kg m^2]
I_UPPER_KG_M2 = M_UPPER_KG * L_UPPER_M**2 / 12.0
I_FORE_KG_M2 = M_FORE_KG * L_FORE_M**2 / 12.0
I_WRIST_KG_M2 = (M_WRIST_KG + M_HOUSING_KG) * L_WRIST_M**2 / 12.0 + 0.005

#: motor rotor inertia reflected to the link side (rotor ~1e-4 kg m^2 x gear ratio 101^2) [kg m^2]
#: (*chosen*; UR does not publish it)
MOTOR_INERTIA_KG_M2 = (1.2, 1.0, 0.25)
