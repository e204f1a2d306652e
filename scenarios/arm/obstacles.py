"""Obstacles whose pose is a function of the configuration: a door the gripper holds swings with
the hand. The scene, the sphere model and the motion certifier treat them through
:class:`MovingObstacle` alone, so a new one (a drawer on a rail, an object carried by a second
arm) is one class, not branches in each.

A moving obstacle says where it is at a configuration (through the tip frames), what it keeps
per configuration for the certifier (``state``), and how far any of its points can move along a
joint-space piece given how far the tips move (``motion``): the certifier adds that to the
robot's own motion bound when it proves the robot clear of the obstacle.
"""
from __future__ import annotations

import abc

import numpy as np

from cmpbench.scenarios.arm import so3


class MovingObstacle(abc.ABC):
    """A box posed by the configuration, with optional drawn-only bodies moving with it."""

    name: str
    #: the pybullet body that collides (set by :meth:`attach`)
    body: int
    #: columns of :meth:`state`
    state_width: int

    @abc.abstractmethod
    def attach(self, scene) -> None:
        """Create its bodies in the :class:`~cmpbench.scenarios.arm.scene.BulletScene`."""

    @abc.abstractmethod
    def place(self, scene, tips: np.ndarray) -> None:
        """Pose its bodies for one configuration's tip frames ``[T, 4, 4]``."""

    @abc.abstractmethod
    def boxes(self, tips: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Its box at configurations with tip frames ``[N, T, 4, 4]``: centres ``[N, 3]``,
        rotations ``[N, 3, 3]`` and half extents ``[3]`` (for the torch clearance)."""

    @abc.abstractmethod
    def state(self, tips: np.ndarray) -> np.ndarray:
        """``[N, S]`` values per configuration (tip frames ``[N, T, 4, 4]``) that :meth:`motion` reads."""

    @abc.abstractmethod
    def motion(self, sa: np.ndarray, sb: np.ndarray, tip_move: np.ndarray) -> np.ndarray:
        """``[P]``: the farthest any point of the obstacle moves along a piece whose ends have
        states ``sa``, ``sb`` ``[P, S]`` and on which tip ``t`` moves at most ``tip_move[:, t]``
        (``inf`` where no bound holds)."""

    @abc.abstractmethod
    def sphere_box(self, tip_link: str) -> tuple:
        """Its description for the compiled sphere model (:class:`cmpbench.scenarios.arm.collision.SphereModel`)."""


class HingedPanel(MovingObstacle):
    """A box turning about a vertical axis at ``hinge`` (x, y) with the tip that holds it: its
    angle is the tip's polar angle about the axis minus ``phi0``, clamped to ``[0, theta_max]``.
    At angle 0 the box has centre ``hinge + local`` at height ``z`` and is axis aligned (half
    extents ``half``); ``visuals`` are drawn-only bodies ``(shape, kwargs, local, z)`` turning with
    it (a handle).

    **Motion.** The angle is ``atan2`` of the tip about the axis, so while the tip stays at least
    ``ρ_min`` from the axis and moves ``m``, the angle changes by at most ``m / ρ_min``
    (``ρ_min ≥ (ρ_a + ρ_b − m) / 2`` from the end distances), provided it does not wrap past ±π;
    a point of the box at most ``R`` from the axis then moves at most ``R · min(Δθ, θ_max)``."""

    state_width = 2

    def __init__(self, name: str, hinge, phi0: float, theta_max: float, local, z: float, half, tip: int = 0,
                 visuals=()) -> None:
        self.name, self.hinge, self.phi0, self.theta_max = name, np.asarray(hinge, float), float(phi0), float(theta_max)
        self.local, self.z, self.half, self.tip = np.asarray(local, float), float(z), np.asarray(half, float), tip
        self.visuals = tuple(visuals)
        #: the farthest point of the box from the axis: the panel spans [0, 2h₀] × [0, 2h₁] from the hinge
        self.radius = float(np.hypot(2 * self.half[0], 2 * self.half[1]))

    def angle(self, tips: np.ndarray) -> np.ndarray:
        """``[N]`` wrapped polar angle of the tip about the axis relative to ``phi0`` (unclamped)."""
        d = tips[:, self.tip, :2, 3] - self.hinge
        return np.remainder(np.arctan2(d[:, 1], d[:, 0]) - self.phi0 + np.pi, 2 * np.pi) - np.pi

    def box(self, theta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(centre, rotation, half extents)`` at angle ``theta``."""
        rot = so3.rot_z(theta)
        return np.append(self.hinge + rot[:2, :2] @ self.local, self.z), rot, self.half

    def attach(self, scene) -> None:
        centre, _, half = self.box(0.0)
        self.body = scene.add_box(self.name, half, centre, rgba=(0.55, 0.4, 0.3, 1))
        self._drawn = [(scene.add_visual(shape, kwargs, np.append(self.hinge + local, z)), np.asarray(local, float), z)
                       for shape, kwargs, local, z in self.visuals]

    def place(self, scene, tips: np.ndarray) -> None:
        theta = float(np.clip(self.angle(tips[None]), 0.0, self.theta_max)[0])
        quat = (0.0, 0.0, np.sin(theta / 2), np.cos(theta / 2))   # Rz(θ)
        rot = so3.rot_z(theta)[:2, :2]
        scene.move(self.body, self.box(theta)[0], quat)
        for body, local, z in self._drawn:
            scene.move(body, np.append(self.hinge + rot @ local, z), quat)

    def boxes(self, tips: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        posed = [self.box(t) for t in np.clip(self.angle(tips), 0.0, self.theta_max)]
        return np.array([c for c, _, _ in posed]), np.array([r for _, r, _ in posed]), self.half

    def state(self, tips: np.ndarray) -> np.ndarray:
        """``(ρ, θ)``: the tip's distance from the axis and its unclamped angle."""
        return np.column_stack([np.linalg.norm(tips[:, self.tip, :2, 3] - self.hinge, axis=1), self.angle(tips)])

    def motion(self, sa: np.ndarray, sb: np.ndarray, tip_move: np.ndarray) -> np.ndarray:
        move = tip_move[:, self.tip]
        rho_min = (sa[:, 0] + sb[:, 0] - move) / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            swing = np.where(rho_min > 0, move / rho_min, np.inf)
        no_wrap = np.maximum(np.abs(sa[:, 1]), np.abs(sb[:, 1])) + swing < np.pi
        return np.where(no_wrap, self.radius * np.minimum(swing, self.theta_max), np.inf)

    def sphere_box(self, tip_link: str) -> tuple:
        return (self.hinge, self.phi0, self.theta_max, self.local, self.z, self.half, tip_link)
