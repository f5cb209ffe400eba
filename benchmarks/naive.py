"""The baseline: the spec's generator and the ZD130S IK of both robots, per step, in plain numpy.

This is deliberately the way a first version is written: every vector is a numpy array of shape
(3,), lengths come from ``np.linalg.norm``, angles from ``np.arctan2``, and each robot's pose goes
through the frame transform (eqs. 1-4) and the IK (eqs. 5-10) as small numpy expressions. It
implements the cell-format spec's reference discretisation ("The generator") independently of
``planner.generator`` and ``limits.kinematics``, so it also serves as a cross-check: the benchmark
compares its joints with the online stepper's after the timed run.

It does not run the per-step limit checks (``planner.online.OnlineStepper.cycle`` does), so
``online_speedup_vs_naive`` understates the speed-up for the same work.
"""

from __future__ import annotations

import numpy as np

from coordmotion.planner.cell import Cell


class NaiveStepper:
    """One :meth:`step` = one sample time of the generator plus IK of both robots (numpy)."""

    def __init__(self, cell: Cell):
        self.dt = cell.sample_time
        ra, rb = cell.robots["A"], cell.robots["B"]
        self.offset = np.asarray(cell.b_in_a, dtype=np.float64)
        self.a = np.asarray(ra.start[:3], dtype=np.float64).copy()
        self.b = np.asarray(rb.start[:3], dtype=np.float64) + self.offset
        self.goal_a = np.asarray(ra.goal, dtype=np.float64)
        self.goal_b = np.asarray(rb.goal, dtype=np.float64) + self.offset
        self.speed = np.array([ra.speed, rb.speed])
        self.gain = np.array([ra.gain, rb.gain])
        self.integral_time = np.array([ra.integral_time, rb.integral_time])
        self.gamma0 = np.array([ra.start[3], rb.start[3]], dtype=np.float64)
        self.frames = [np.asarray(ra.task_in_base, dtype=np.float64), np.asarray(rb.task_in_base, dtype=np.float64)]
        self.links = [ra.model.links, rb.model.links]
        v0 = self.b - self.a
        self.l0 = np.linalg.norm(v0)
        self.heading0 = np.arctan2(v0[1], v0[0])
        self.heading = self.heading0
        self.integral = np.zeros(2)
        self.jt1 = np.zeros(2)
        self.joints = np.zeros(8)

    def _programmed(self, p: np.ndarray, goal: np.ndarray, speed: float) -> np.ndarray:
        e = goal - p
        n = np.linalg.norm(e)
        if n > speed * self.dt:
            return speed * e / n
        return e / self.dt

    def step(self) -> np.ndarray:
        """Advance one sample time; the joints (8,) in deg of both robots."""
        dt = self.dt
        v = self.b - self.a
        length = np.linalg.norm(v)
        u = v / length
        dl = length - self.l0
        self.integral += dl * dt
        vc = self.gain * (dl + self.integral / self.integral_time)
        va = self._programmed(self.a, self.goal_a, self.speed[0])
        vb = self._programmed(self.b, self.goal_b, self.speed[1])
        self.a = self.a + (va + vc[0] * u) * dt
        self.b = self.b + (vb - vc[1] * u) * dt
        v = self.b - self.a
        heading = np.arctan2(v[1], v[0])
        heading += 2.0 * np.pi * np.round((self.heading - heading) / (2.0 * np.pi))
        self.heading = heading
        gamma = self.gamma0 + np.degrees(heading - self.heading0)
        for i, p in enumerate((self.a, self.b - self.offset)):
            self.joints[4 * i: 4 * i + 4] = self._ik(i, p, gamma[i])
        return self.joints

    def _ik(self, i: int, p_task: np.ndarray, gamma: float) -> np.ndarray:
        frame, links = self.frames[i], self.links[i]
        g = np.radians(frame[3])
        rot = np.array([[np.cos(g), -np.sin(g)], [np.sin(g), np.cos(g)]])
        xy = frame[:2] + rot @ p_task[:2]  # eqs. (1), (2)
        z = frame[2] + p_task[2]  # eq. (3)
        radius = np.linalg.norm(xy)
        q1 = np.arctan2(xy[1], xy[0])  # eq. (5)
        q1 += 2.0 * np.pi * np.round((self.jt1[i] - q1) / (2.0 * np.pi))
        self.jt1[i] = q1
        wrist = np.array([radius - links.l3 - links.l5, z - links.l4 + links.l6])  # eqs. (6), (7)
        d = np.linalg.norm(wrist)  # eq. (8)
        d = np.clip(d, abs(links.l1 - links.l2), links.l1 + links.l2)
        cos_beta = np.clip((links.l1**2 + d**2 - links.l2**2) / (2.0 * links.l1 * d), -1.0, 1.0)
        lower = np.arctan2(wrist[1], wrist[0]) + np.arccos(cos_beta)  # eq. (9)
        elbow = wrist * (d / np.linalg.norm(wrist)) - links.l1 * np.array([np.cos(lower), np.sin(lower)])
        q3 = np.arctan2(elbow[1], elbow[0])  # eq. (10)
        q_deg = np.degrees(np.array([q1, 0.5 * np.pi - lower, q3]))
        return np.array([q_deg[0], q_deg[1], q_deg[2], gamma + np.degrees(g) - q_deg[0]])
