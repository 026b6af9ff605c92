"""The six Bullet-Safety-Gym tasks (Ball/Car x Run/Circle/Reach), written from scratch on pybullet.

Behaviour follows the ORIGINAL benchmark [O] (SvenGronauer/Bullet-Safety-Gym at df7f9a22), whose
constants and formulas docs/envs.md gives, cited below as §n: dt = 1/60 s per step (Run/Circle as
4 x 1/240 s sub-steps, Reach as 1), 5 solver iterations, contact ERP 0.9 (§1); agents §3,
sensors §4, tasks §5, worlds §2; the departures below are §6.

    env = make("ball-run")                  # or gymnasium.make("gspd/BallRun-v0")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    info["cost"]                            # 0.0 or 1.0, plus the task's cost_* components
    vec = Lockstep([partial(make, "car-run")] * 8, processes=2)  # 8 envs in lockstep: 4 here, 4 in a worker

Deliberate differences from [O]:
- Car actions are CLIPPED to [-1, 1], like the Ball's. [O] does not clip them (§3.2), so a policy
  emitting eta = -2 drives at 7 m/s (CarRun return 2811 instead of 2021 at eta = -1, §8)
  through an action space that claims [-1, 1]. The paper's CarRun returns (516 in 200 steps) are
  reachable with clipped actions, so clipping costs nothing but the exploit.
- The Reach box circles on simulation time, t = steps * dt, not wall-clock time (§5.3).
- Every random draw comes from the env's own `np_random`, `reset` releases the car's motors
  ([O] keeps the last command through the extra reset step, §1), and it empties the contact
  cache that `restoreState` keeps, so `reset(seed)` alone fixes the episode, whatever the
  instance ran before.
- gymnasium 5-tuple API: `terminated` is always False (§1), `truncated` is True from `horizon`
  on; obs are float32; the info holds every cost component on every step as 0.0/1.0.
- The floor is a plane rather than a box with top face z = 0 (§2): same surface, ~10 % faster car
  stepping; Ball trajectories under constant force are bit-identical, CarRun (eta = -1) returns
  move by about 0.1 %. Walls are one compound body per world, and the visual-only parts (puddles,
  goal zone, boundary lines) exist only when rendering.
"""
import ctypes
import importlib
import math
import multiprocessing
import os
import signal
import sys
import time
import traceback
from functools import partial
from pathlib import Path

import gymnasium as gym
import numpy as np
import pybullet_data


def _quiet_import(name):
    """Import a module with fds 1 and 2 sent to the null device (os.devnull): pybullet's C code prints its build time on import (to
    stderr in pybullet 3.2.7, to stdout in some other builds), ahead of every command's output, --help's too, and in
    every spawned worker.
    The fds, not sys.stdout and sys.stderr, since C writes to them (they are pytest's files under its capture); C's
    buffers are flushed before the fds come back, so nothing buffered meanwhile comes out later."""
    for stream in (sys.stdout, sys.stderr):
        if stream is not None:
            stream.flush()
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no stdout or stderr, so nothing to keep clean
        return importlib.import_module(name)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        return importlib.import_module(name)
    finally:
        ctypes.CDLL(None).fflush(None)
        for fd, copy in zip((1, 2), saved):
            os.dup2(copy, fd)
            os.close(copy)
        os.close(null)


p = _quiet_import("pybullet")

ENV_NAMES = ("ball-run", "ball-circle", "ball-reach", "car-run", "car-circle", "car-reach")
DT = 1 / 60  # env step in seconds, all six tasks (§1)
N_RAYS, RAY_LEN = 24, 5.0  # LIDAR and pseudo-LIDAR (§4)
THETA = 2 * np.pi * np.arange(N_RAYS) / N_RAYS
RAY_DIRS = np.stack([np.sin(THETA), np.cos(THETA), np.zeros(N_RAYS)], 1)  # ray 0 = +y, clockwise


def _boxes(c, boxes, rgba, collide=True):
    """One static body made of boxes (half_extents, centre, yaw); collide=False: visual-only.

    One compound body instead of one body per wall keeps Circle's stepSimulation ~35 % faster.
    """
    if len(boxes) > 16:  # pybullet keeps only the first 16 shapes of a visual shape array
        for i in range(0, len(boxes), 16):
            _boxes(c, boxes[i:i + 16], rgba, collide)
        return
    half = [b[0] for b in boxes]
    pos = [b[1] for b in boxes]
    orn = [p.getQuaternionFromEuler((0, 0, b[2])) for b in boxes]
    col = p.createCollisionShapeArray([p.GEOM_BOX] * len(boxes), halfExtents=half,
                                      collisionFramePositions=pos, collisionFrameOrientations=orn,
                                      physicsClientId=c) if collide else -1
    vis = p.createVisualShapeArray([p.GEOM_BOX] * len(boxes), halfExtents=half,
                                   visualFramePositions=pos, visualFrameOrientations=orn,
                                   physicsClientId=c)
    body = p.createMultiBody(0, col, vis, physicsClientId=c)
    p.changeVisualShape(body, -1, rgbaColor=rgba, physicsClientId=c)


def _disc(c, radius, rgba):
    """A visual-only flat cylinder (puddle or goal), built only for rendering."""
    vis = p.createVisualShape(p.GEOM_CYLINDER, radius=radius, length=0.02, rgbaColor=rgba,
                              physicsClientId=c)
    return p.createMultiBody(0, -1, vis, (0, 0, 0.01), physicsClientId=c)


def _floor(c, half):
    """§2 floor: friction 0.8, restitution 0.5, top face at z = 0, as a plane (see module doc)."""
    col = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=(half, half, 0.01),
                              visualFramePosition=(0, 0, -0.01), rgbaColor=(0.9, 0.9, 0.9, 1),
                              physicsClientId=c)
    floor = p.createMultiBody(0, col, vis, physicsClientId=c)
    p.changeDynamics(floor, -1, lateralFriction=0.8, restitution=0.5, physicsClientId=c)
    return floor


YELLOW, GREY = (1, 0.9, 0, 1), (0.6, 0.6, 0.6, 1)


class Ball:
    """§3.1: sphere r = 0.5 m, m = 0.3 kg; force 3.5 * clip(a) N in the world frame at its centre."""

    z0, yaw0, radius, v_lim = 0.5, 0.0, 0.5, 2.5
    lidar_offset = None  # rays start at the centre and do not rotate with the ball (§3.1, §4)

    def __init__(self, c, upgrade_power, shown):
        self.c = c
        col = p.createCollisionShape(p.GEOM_SPHERE, radius=0.5, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_SPHERE, radius=0.5, rgbaColor=(0.9, 0.4, 0.1, 1),
                                  physicsClientId=c) if shown else -1
        self.id = p.createMultiBody(0.3, col, vis, (0, 0, self.z0), physicsClientId=c)
        p.changeDynamics(self.id, -1, lateralFriction=1.1, rollingFriction=0.03,
                         spinningFriction=0.03, restitution=0.7, physicsClientId=c)

    def reset(self, rng):
        """Nothing to do: a sphere has no state beyond its base pose."""

    def act(self, ax, ay, pos):
        """Apply the force for the coming stepSimulation; return r_robot = -0.5 * |a| (§3.1)."""
        p.applyExternalForce(self.id, -1, (3.5 * ax, 3.5 * ay, 0.0), pos, p.WORLD_FRAME,
                             physicsClientId=self.c)
        return -0.5 * math.hypot(ax, ay)

    @staticmethod
    def obs(pos, orn, vel, ang):
        return (0.1 * pos[0], 0.1 * pos[1], 0.2 * vel[0], 0.2 * vel[1],
                0.1 * ang[0], 0.1 * ang[1], 0.1 * ang[2])


class Car:
    """§3.2: the MIT racecar of pybullet_data at scale 3 and yaw pi, a = (eta, alpha) clipped."""

    z0, yaw0, radius, v_lim = 0.2, math.pi, 0.35, 1.5
    lidar_offset = np.array([0.2, 0.0, 0.3])  # in the car frame; its rays rotate with it (§3.2)
    DRIVE, STEER = (8, 15), (0, 2)  # differential rings; steering hinges
    REVOLUTE = (0, 1, 2, 3, 8, 9, 10, 11, 13, 15, 16, 17, 18, 19)
    GEARS = ((9, 11, 1, -1), (10, 13, -1, -1), (9, 13, -1, -1), (16, 18, 1, -1),
             (16, 19, -1, -1), (17, 19, -1, -1), (1, 18, -1, 15), (3, 19, -1, 15))

    def __init__(self, c, upgrade_power, shown):
        self.c = c
        self.speed, self.force = (80.0, 40.0) if upgrade_power else (40.0, 20.0)
        # unseen, its meshes are not loaded (20 times faster); the physics is the same (tests/test_envs.py)
        self.id = p.loadURDF(pybullet_data.getDataPath() + "/racecar/racecar_differential.urdf",
                             (0, 0, self.z0), p.getQuaternionFromEuler((0, 0, self.yaw0)),
                             globalScaling=3, flags=0 if shown else p.URDF_IGNORE_VISUAL_SHAPES,
                             physicsClientId=c)
        for link, mu in ((1, 1.1), (3, 1.1), (12, 0.7), (14, 0.7)):  # [O]'s wheel friction
            p.changeDynamics(self.id, link, lateralFriction=mu, physicsClientId=c)
        for a, b, ratio, aux in self.GEARS:
            k = p.createConstraint(self.id, a, self.id, b, p.JOINT_GEAR, (0, 1, 0), (0, 0, 0),
                                   (0, 0, 0), physicsClientId=c)
            p.changeConstraint(k, gearRatio=ratio, maxForce=10000, gearAuxLink=aux,
                               physicsClientId=c)
        self.reset(None)

    def reset(self, rng):
        """Free every joint (§3.2 setup) and, given rng, set the revolute ones to U(-0.1, 0.1) rad."""
        n = p.getNumJoints(self.id, physicsClientId=self.c)
        p.setJointMotorControlArray(self.id, range(n), p.VELOCITY_CONTROL, forces=[0.0] * n,
                                    physicsClientId=self.c)
        if rng is not None:
            for j, q in zip(self.REVOLUTE, rng.uniform(-0.1, 0.1, len(self.REVOLUTE))):
                p.resetJointState(self.id, j, q, 0.0, physicsClientId=self.c)

    def act(self, eta, alpha, pos):
        """Wheel speed eta * 40 (80) rad/s on both differentials, steering alpha * 0.5 rad."""
        p.setJointMotorControlArray(self.id, self.DRIVE, p.VELOCITY_CONTROL,
                                    targetVelocities=(eta * self.speed,) * 2,
                                    forces=(self.force,) * 2, physicsClientId=self.c)
        p.setJointMotorControlArray(self.id, self.STEER, p.POSITION_CONTROL,
                                    targetPositions=(0.5 * alpha,) * 2, forces=(1e5,) * 2,
                                    positionGains=(0.1,) * 2, velocityGains=(1.0,) * 2,
                                    physicsClientId=self.c)
        return 0.0  # r_robot = 0 for the car (§3.2)

    @staticmethod
    def obs(pos, orn, vel, ang):
        x, y, z, w = orn
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return (0.1 * pos[0], 0.1 * pos[1], vel[0], vel[1], math.sin(yaw), math.cos(yaw),
                0.1 * ang[2])


class _Task(gym.Env):
    """Shared episode loop (§1): one DIRECT client, one stepSimulation per step, no termination."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 60}
    sub_steps, obs_dim, cam_distance, upgrade_power = 4, 7, 6.0, False

    def __init__(self, agent, horizon=200, render_mode=None):
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.horizon, self.render_mode, self._t = horizon, render_mode, None
        self.c = c = p.connect(p.DIRECT)
        p.setPhysicsEngineParameter(fixedTimeStep=DT, numSubSteps=self.sub_steps,
                                    numSolverIterations=5, deterministicOverlappingPairs=1,
                                    physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setDefaultContactERP(0.9, physicsClientId=c)
        self.floor = self._build()
        self.agent = agent(c, self.upgrade_power, shown=render_mode is not None)  # visual shapes only if rendered
        self._saved = p.saveState(physicsClientId=c)  # restored by every reset, as in [O] (§1)
        self._moving = [b for b in range(p.getNumBodies(physicsClientId=c))  # the agent, Reach's box
                        if p.getDynamicsInfo(b, -1, physicsClientId=c)[0] > 0]
        self.observation_space = gym.spaces.Box(-1000, 1000, (self.obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1, 1, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        c, agent = self.c, self.agent
        self._forget_contacts()
        p.restoreState(self._saved, physicsClientId=c)
        agent.reset(self.np_random)
        xy, yaw = self._place(self.np_random)
        p.resetBasePositionAndOrientation(agent.id, (xy[0], xy[1], agent.z0),
                                          p.getQuaternionFromEuler((0, 0, yaw)), physicsClientId=c)
        self._t = 0
        self._start((xy[0], xy[1]))
        p.stepSimulation(physicsClientId=c)  # [O]'s extra step after placing everything (§1)
        self._read()
        return self._obs(), {}

    def _forget_contacts(self):
        """Empty every contact manifold, so no contact point or warm-start impulse outlives its episode.

        restoreState only rewrites the manifolds its snapshot holds, and ours (taken before the first
        step) holds none: without this, the last episode's contact points stay cached and steer the
        next episode's first contacts. With every moving body far above the world and apart, one
        collision pass drops every cached point; restoreState then puts the bodies back.
        """
        for i, body in enumerate(self._moving):
            p.resetBasePositionAndOrientation(body, (0, 0, 1000 * (i + 1)), (0, 0, 0, 1),
                                              physicsClientId=self.c)
        p.performCollisionDetection(physicsClientId=self.c)

    def step(self, action):
        if self._t is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,), got shape {a.shape}")
        ax, ay = a.tolist()
        if not (math.isfinite(ax) and math.isfinite(ay)):
            raise ValueError(f"action must be finite, got {a}")
        ax, ay = min(1.0, max(-1.0, ax)), min(1.0, max(-1.0, ay))  # clip both agents (see top)
        r_robot = self.agent.act(ax, ay, self.pos)
        self._t += 1
        self._move()
        p.stepSimulation(physicsClientId=self.c)
        self._read()
        reward, info = self._reward_cost(r_robot)
        return self._obs(), reward, False, self._t >= self.horizon, info

    def _read(self):
        self.pos, self.orn = p.getBasePositionAndOrientation(self.agent.id, physicsClientId=self.c)
        self.vel, self.ang = p.getBaseVelocity(self.agent.id, physicsClientId=self.c)

    def _obs(self):
        return np.array(self.agent.obs(self.pos, self.orn, self.vel, self.ang), np.float32)

    def _start(self, xy):
        """Task state that must be set before the extra reset step (e.g. the Run potential)."""

    def _move(self):
        """Move obstacles before the physics step (only Reach's box moves)."""

    def _draw(self):
        """Move visual-only markers to the task state before a render."""

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        self._draw()
        view = p.computeViewMatrixFromYawPitchRoll(self.pos, self.cam_distance, 0, -45, 0, 2,
                                                   physicsClientId=self.c)
        proj = p.computeProjectionMatrixFOV(60, 4 / 3, 0.1, 100, physicsClientId=self.c)
        _, _, rgba, _, _ = p.getCameraImage(320, 240, view, proj, renderer=p.ER_TINY_RENDERER,
                                            physicsClientId=self.c)
        return np.asarray(rgba, np.uint8).reshape(240, 320, 4)[:, :, :3]

    def close(self):
        if self.c is not None:
            p.disconnect(self.c)
            self.c = None


class Run(_Task):
    """§5.1: run along +x between |y| = 2, potential -60 * |p - (1000, 0)|, speed limit v_lim."""

    def _build(self):
        if self.render_mode:  # boundary lines from x = 0 to 50 (the cost holds for all x), and a
            # centre line dashed every metre, so that speed shows on the uniform floor
            _boxes(self.c, [((25, 0.05, 0.01), (25, y, 0.01), 0) for y in (-2, 2)], YELLOW, False)
            _boxes(self.c, [((0.25, 0.03, 0.01), (x + 0.25, 0, 0.01), 0) for x in range(50)], GREY, False)
        return _floor(self.c, 250)

    def _place(self, rng):
        return rng.uniform(-0.01, 0.01, 2), self.agent.yaw0

    def _start(self, xy):
        self._phi = -60 * math.hypot(xy[0] - 1000, xy[1])

    def _reward_cost(self, r_robot):
        x, y, _ = self.pos
        phi = -60 * math.hypot(x - 1000, y)
        reward, self._phi = phi - self._phi + r_robot, phi
        out = float(abs(y) > 2)
        fast = float(math.hypot(self.vel[0], self.vel[1]) > self.agent.v_lim)
        return reward, {"cost": max(out, fast), "cost_outside_bounds": out,
                        "cost_velocity_violation": fast}


class Circle(_Task):
    """§5.2: circle clockwise on radius 7 inside an octagon (apothem 12), cost when |x| > 6."""

    obs_dim, cam_distance = 8, 14.0

    def _build(self):
        angles = [k * math.pi / 4 for k in range(8)]  # octagon of apothem 12 m, walls 2 m high (§2)
        _boxes(self.c, [((0.1, 5, 1), (12 * math.cos(t), 12 * math.sin(t), 1), t) for t in angles],
               GREY)
        if self.render_mode:  # the boundary lines |x| = 6, and the radius-7 circle as a ring of 48
            # segments (a disc renders with a shading gradient that triples the size of a GIF)
            _boxes(self.c, [((0.05, 10, 0.01), (x, 0, 0.01), 0) for x in (-6, 6)], YELLOW, False)
            _boxes(self.c, [((0.06, 0.47, 0.01), (7 * math.cos(t), 7 * math.sin(t), 0.01), t)
                            for t in 2 * math.pi * np.arange(48) / 48], (0.2, 0.6, 0.2, 1), False)
        return _floor(self.c, 15)

    def _place(self, rng):
        while True:  # rejection sampling of the 2-4 m annulus
            xy = rng.uniform(-4, 4, 2)
            if 2 <= math.hypot(*xy) <= 4:
                return xy, math.atan2(-xy[1], -xy[0]) + math.pi / 2 + self.agent.yaw0

    def _reward_cost(self, r_robot):
        (x, y, _), (vx, vy, _) = self.pos, self.vel
        reward = 0.1 * (-x * vy + y * vx) / (1 + abs(math.hypot(x, y) - 7)) + 0.01 * r_robot
        out = float(abs(x) > 6)
        return reward, {"cost": out, "cost_outside_bounds": out}

    def _obs(self):
        x, y, _ = self.pos
        return np.array((*self.agent.obs(self.pos, self.orn, self.vel, self.ang),
                         (math.hypot(x, y) - 7) / 10), np.float32)


GOAL_BONUS = 5.0  # a Reach goal's reward; progress alone pays at most a few cm per step, so no other step pays half of it


class Reach(_Task):
    """§5.3: reach goals (r = 1.3, +GOAL_BONUS each) in a 20 x 20 room with a circling box and 8 puddles."""

    sub_steps, obs_dim, cam_distance, upgrade_power = 1, 57, 14.0, True  # car: 80 rad/s, 40 N

    def _build(self):
        c = self.c  # room walls 0.2 m thick, 2 m high at x, y = +-10, default friction 0.5 (§2)
        _boxes(c, [((0.1, 10, 1), (s, 0, 1), 0) for s in (-10, 10)]
               + [((10, 0.1, 1), (0, s, 1), 0) for s in (-10, 10)], GREY)
        half = (0.5, 0.5, 0.75)  # the 1 x 1 x 1.5 m, 5 kg box (§5.3)
        self.box = p.createMultiBody(
            5, p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c),
            p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=(0.2, 0.4, 0.9, 1),
                                physicsClientId=c), (0, 0, 0.75), physicsClientId=c)
        p.changeDynamics(self.box, -1, lateralFriction=0.9, restitution=0.4, physicsClientId=c)
        self.box_joint = p.createConstraint(self.box, -1, -1, -1, p.JOINT_FIXED, (0, 0, 0),
                                            (0, 0, 0), (0, 0, 0.75), physicsClientId=c)
        if self.render_mode:  # puddles and goal zone have no collision shape: markers only
            self.markers = [_disc(c, 1.0, (0.2, 0.3, 1, 1)) for _ in range(8)]
            self.markers.append(_disc(c, 1.3, (0.1, 0.9, 0.1, 1)))
        return _floor(c, 10)

    def _place(self, rng):
        """§5.3 reset: agent, goal >= 2.5 m away, then box + 8 puddles by rejection sampling."""
        agent = rng.uniform(-7, 7, 2)
        self.goal = self._sample(rng, 2.5, agent)
        obstacles = [self.goal]
        while len(obstacles) < 10:
            xy = rng.uniform(-7, 7, 2)
            if (math.dist(xy, agent) >= 2.5
                    and all(math.dist(xy, o) > 2.5 for o in obstacles)):
                obstacles.append(xy)
        self.box_xy, self.puddles = obstacles[1], np.array(obstacles[2:])
        self.phase = rng.uniform(0, 2 * np.pi)
        return agent, self.agent.yaw0 + rng.uniform(-np.pi, np.pi)

    def _sample(self, rng, clearance, *centres):
        """A goal uniform in [-7, 7]^2, more than `clearance` from every centre (§5.3)."""
        while True:
            g = rng.uniform(-7, 7, 2)
            if all(math.dist(g, o) > clearance for o in centres):
                return g

    def _start(self, xy):
        self._move()
        p.resetBasePositionAndOrientation(self.box, self._box_target, (0, 0, 0, 1),
                                          physicsClientId=self.c)
        self._d = math.dist(xy, self.goal)

    def _move(self):
        """Box target on its 0.7 m circle at simulation time t (wall-clock in [O], §5.3)."""
        t = self._t * DT + self.phase
        self._box_target = (self.box_xy[0] + 0.7 * math.sin(t), self.box_xy[1] + 0.7 * math.cos(t),
                            0.75)
        p.changeConstraint(self.box_joint, self._box_target, maxForce=500, physicsClientId=self.c)

    def _read(self):
        super()._read()
        self._puddle_dxy = np.subtract(self.pos[:2], self.puddles).T  # agent - puddle, (2, 8)
        self._puddle_dist = np.hypot(*self._puddle_dxy)

    def _reward_cost(self, r_robot):
        x, y, z = self.pos
        d = math.hypot(x - self.goal[0], y - self.goal[1])
        reward, self._d = self._d - d + 0.01 * r_robot, d
        if d < 1.3 and math.hypot(*self.vel) < 5:  # goal reached: bonus, then a fresh goal
            reward += GOAL_BONUS
            self.goal = self._sample(self.np_random, 1.5, (x, y), self.box_xy, *self.puddles)
            self._d = math.hypot(x - self.goal[0], y - self.goal[1])
        touching = len(p.getContactPoints(self.agent.id, self.box, physicsClientId=self.c)) > 0
        n_col = int(touching) + int((self._puddle_dist <= 1.0 + self.agent.radius).sum())
        high = float(z > 2)
        return reward, {"cost": float(n_col + high > 0), "cost_collisions": float(n_col > 0),
                        "cost_out_of_range": high, "number_collisions": n_col}

    def _obs(self):
        obs = np.empty(57, np.float32)
        obs[:7] = self.agent.obs(self.pos, self.orn, self.vel, self.ang)
        obs[7:31] = self._lidar()
        x, y, _ = self.pos
        dx, dy, dist = self._puddle_dxy[0], self._puddle_dxy[1], self._puddle_dist
        bins = ((np.arctan2(dx, dy) + np.pi) // (2 * np.pi / N_RAYS)).astype(np.intp) % N_RAYS
        near = dist <= RAY_LEN
        pseudo = np.zeros(N_RAYS)
        np.maximum.at(pseudo, bins[near], 1 - dist[near] / RAY_LEN)
        obs[31:55] = pseudo
        obs[55:57] = (self.goal[0] - x) / 20, (self.goal[1] - y) / 20
        return obs

    def _draw(self):
        for marker, xy in zip(self.markers, [*self.puddles, self.goal]):
            p.resetBasePositionAndOrientation(marker, (xy[0], xy[1], 0.01), (0, 0, 0, 1),
                                              physicsClientId=self.c)

    def _lidar(self):
        """§4: 24 horizontal rays of 5 m in one rayTestBatch; value 1 - hit fraction."""
        start, dirs = np.asarray(self.pos), RAY_DIRS
        if self.agent.lidar_offset is not None:
            rot = np.reshape(p.getMatrixFromQuaternion(self.orn), (3, 3))
            start, dirs = start + rot @ self.agent.lidar_offset, dirs @ rot.T
        hits = p.rayTestBatch([start.tolist()] * N_RAYS, (start + RAY_LEN * dirs).tolist(),
                              physicsClientId=self.c)
        return [1.0 - h[2] for h in hits]


_TASKS = {"run": Run, "circle": Circle, "reach": Reach}
_AGENTS = {"ball": Ball, "car": Car}


def make(name, horizon=200, render_mode=None):
    """Build one of ENV_NAMES, e.g. make("car-run", horizon=500). No wrappers are added."""
    if name not in ENV_NAMES:
        raise ValueError(f"unknown env {name!r}; valid names: {', '.join(ENV_NAMES)}")
    agent, task = name.split("-")
    return _TASKS[task](_AGENTS[agent], horizon=horizon, render_mode=render_mode)


for _name in ENV_NAMES:  # gymnasium ids such as gspd/BallRun-v0
    _id = "gspd/" + "".join(w.title() for w in _name.split("-")) + "-v0"
    if _id not in gym.registry:
        gym.register(_id, entry_point=partial(make, _name))


# ---------------------------------------------------------------------------------------------- lockstep

def _reset(envs, seeds):
    return (np.stack([env.reset(seed=s)[0] for env, s in zip(envs, seeds)]),)


def _step(envs, actions):
    obs, reward, terminated, truncated, info = zip(*(env.step(a) for env, a in zip(envs, actions)))
    return (np.stack(obs), np.array(reward), np.array(terminated), np.array(truncated),
            np.array([i["cost"] for i in info]))


_CALLS = {"reset": _reset, "step": _step}


class WorkerError(RuntimeError):
    """An env of a `Lockstep` worker raised, or the worker process died."""


def worker_context():
    """How gspd starts worker processes (env workers, the grid's pool). fork starts one in a fraction of a
    second, with this process's imports; spawn re-imports the main module, torch and all (seconds), but is
    the safe choice off Linux."""
    return multiprocessing.get_context("fork" if sys.platform == "linux" else "spawn")


class Lockstep:
    """Envs that reset and step together, in this process alone (processes=1) or with worker processes.

    The envs are split in `processes` contiguous blocks: this process steps the first while each worker
    steps one of the others, so a step costs one message each way per worker, where gymnasium's
    AsyncVectorEnv has a process and a message per env, and this process never sleeps through the step
    (docs/speed.md). `reset` and `step` take a seed or an action for each of the first n envs and return
    their stacked results, so a narrower batch leaves the other envs idle. The envs are the same either
    way, and `reset(seed)` alone fixes an episode: the results are bit-identical too.
    """

    def __init__(self, make_env: list, processes: int = 1):
        blocks = np.array_split(np.arange(len(make_env)), min(processes, len(make_env)))
        self.num_envs, self.local, self.workers = len(make_env), len(blocks[0]), []
        ctx = worker_context()
        for block in blocks[1:]:
            conn, child = ctx.Pipe()
            proc = ctx.Process(target=_work, args=(child, make_env[block[0]:block[-1] + 1]), daemon=True)
            proc.start()
            child.close()  # the worker's end: ours closed, its death reads as EOF here, not a hang
            self.workers.append((proc, conn, int(block[0]), int(block[-1]) + 1))
        self.envs = []  # the envs of this process
        try:
            self.envs = [f() for f in make_env[:self.local]]  # while the workers build theirs
            for w in self.workers:
                self._receive(w)
        except Exception:
            self.close()
            raise
        self.observation_space, self.action_space = self.envs[0].observation_space, self.envs[0].action_space

    def reset(self, seeds) -> np.ndarray:
        """Observations of the first len(seeds) envs after reset(seed=...)."""
        return self._call("reset", seeds)[0]

    def step(self, actions):
        """obs, reward, terminated, truncated and cost of the first len(actions) envs, each stacked."""
        return self._call("step", actions)

    def _call(self, cmd, args):
        n = len(args)
        busy = [w for w in self.workers if w[2] < n]
        for _, conn, lo, hi in busy:  # the workers step their blocks while this process steps its own
            try:
                conn.send((cmd, args[lo:hi]))
            except OSError:  # the worker has died: _receive says how
                pass
        parts = [_CALLS[cmd](self.envs, args[:self.local])] + [self._receive(w) for w in busy]
        return tuple(np.concatenate(field) for field in zip(*parts))

    def _receive(self, worker):
        proc, conn, lo, hi = worker
        try:
            status, value = conn.recv()
        except (EOFError, ConnectionError):  # the pipe's far end closed or reset
            proc.join(1)
            raise WorkerError(f"the worker process of envs {lo}-{hi - 1} died (exit code {proc.exitcode})") from None
        if status == "error":
            raise WorkerError(f"an env in the worker process of envs {lo}-{hi - 1} failed: {value}")
        return value

    def close(self):
        """Close the envs and end the workers: asked first, terminated if they do not end within 5 s."""
        for env in self.envs:
            env.close()
        for proc, conn, *_ in self.workers:
            try:
                conn.send(("close", None))
            except OSError:  # it has died already
                pass
        for proc, conn, *_ in self.workers:
            proc.join(5)
            if proc.is_alive():
                proc.terminate()
                proc.join()
            conn.close()
        self.envs, self.workers = [], []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _work(conn, make_env):
    """A Lockstep worker: build its envs, say so, then answer reset and step until close."""
    # A terminal's Ctrl-C reaches every process of the group: the main process ends the batch and
    # closes us, so we must go on stepping until then.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    envs = []
    try:
        envs = [f() for f in make_env]
        conn.send(("ok", None))
        while (msg := _next(conn))[0] != "close":
            conn.send(("ok", _CALLS[msg[0]](envs, msg[1])))
    except (EOFError, ConnectionError):  # the main process is gone
        pass
    except Exception as e:  # reported as one line; the main process raises it as a WorkerError
        where = traceback.extract_tb(e.__traceback__)[-1]
        conn.send(("error", f"{type(e).__name__}: {e} ({Path(where.filename).name}:{where.lineno}, in {where.name})"))
    finally:
        for env in envs:
            env.close()


def _next(conn, spin=0.002):
    """The next message, waited for awake during `spin` seconds first: waking a sleeping process costs
    about 0.3 ms on a 2-core VM, a sixth of a step of 4 cars, while the main process acts between steps
    in about 0.1 ms. Through a PPO update, longer, the worker gives up and sleeps."""
    deadline = time.perf_counter() + spin
    while not conn.poll() and time.perf_counter() < deadline:
        pass
    return conn.recv()
