"""Robot-agnostic arm scenarios: a robot is configuration, not code.

An arm scenario (:class:`~cmpbench.scenarios.arm.scenario.ArmScenario`) is built from

* an :class:`~cmpbench.scenarios.arm.scene.Arm`: a URDF (a chain or a tree; tool parts appended
  as fixed links by :mod:`.urdf`), its actuated joints in configuration order, the links that
  carry collision geometry and the pairs never in contact;
* a :class:`~cmpbench.scenarios.arm.task.TaskConstraint` on one or more tool frames (*tips*):
  :class:`~cmpbench.scenarios.arm.upright.UprightAxis` (a held cup), :class:`~cmpbench.scenarios.arm.arc.PoseOnArc`
  (a door handle), :class:`~cmpbench.scenarios.arm.relative_pose.RelativePose` (two arms holding one
  object: a closed chain is a constraint on two tips of a tree);
* joint limits, static boxes and :class:`~cmpbench.scenarios.arm.obstacles.MovingObstacle` s
  (obstacles posed by the configuration, such as a held door's panel);
* the links' fitted sphere model (:mod:`.spheres`; :mod:`.collision` is its compiled kernel).

The modules, one concern each: :mod:`.chain` (the URDF's kinematic tree), :mod:`.kinematics`
(compiled and torch forward kinematics, Jacobians, IK for any number of joints), :mod:`.so3`,
:mod:`.task` with :mod:`.upright`, :mod:`.arc` and :mod:`.relative_pose`, :mod:`.obstacles`, :mod:`.scene` (the exact
pybullet scene, the judge's geometry), :mod:`.motion` (certified segments),
:mod:`.clearance` (a conservative torch clearance) and :mod:`.render`.
"""
