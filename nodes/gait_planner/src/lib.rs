//! Gait planner: footsteps, ZMP preview control / 3D-LIPM, swing feet, analytic leg IK, GOTO navigation.
