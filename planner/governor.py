"""The online governor: the raw generator run, re-timed online within the joint limits.

What the offline program does with a whole raw run (the paper's generator at its programmed
speeds, then a time-optimal timing of that path within the limits), the governor does online
over a receding horizon. The paper's generator, PI distance corrector included, runs unchanged
at override 1 ahead of the output (:class:`~planner.online.OnlineStepper` steps it and hands its
rows to :meth:`Governor.append`, each TCP pair first moved half the distance change each along
its line: the offline ``rigid-length`` repair, so the length written is the start distance).
The output follows the uniform quadratic B-spline whose control points are those rows (the
first and last doubled, so it starts and ends on them at rest): on straight-line motion it is
the raw path, and where the generator bends the joint path (a robot stops dead on its goal) the
bend is spread over one sample. Each cycle the governor chooses how far along it to go: the path
parameter ``s`` (control points) advances by ``sigma`` per cycle; 1 point per cycle with one raw
sample per point is the raw run's own timing.

The joint limits are mapped to the path parameter per piece i of the spline (slopes h_i,
h_i+1, curvature e_i = h_i+1 - h_i per joint, deg per point), as in a phase-plane timing (TOPP):
velocity sigma <= V / |h| (V = CHECK_MARGIN v_max dt); the bend sigma^2 |e| <= A (A =
PLAN_MARGIN a_max dt^2); the pace cap of the offline program, no TCP faster than the larger of
its programmed speed and its raw speed there; and the path deceleration left beside the
curvature's own acceleration, (A - |e| sigma^2) / |h|. A backward pass gives the largest sigma
at each point from which the pair can still brake to rest at the end of the horizon
(sqrt(sigma_i+1^2 + 2 decel), a 1-D double integrator in the path parameter; a bend is crossed
at a steady pace, braking done before it; the piece onto the end stops by its own curvature).
The end of the horizon counts as a stop until the raw run has ended there, so the stepper keeps
the raw run a braking distance ahead. Each cycle the step is the largest up to sigma + decel
that the braking bound allows and, below that, the largest whose row (its finite differences
against the last row and velocity) keeps every joint within CHECK_MARGIN of its v and a limits
(bracketed bisections); where no step does, the one that breaks them least.

Where nothing binds, in the corrector's settling tail (seconds of raw time over hundredths of a
millimetre), a control point is taken every few raw samples (doubling up to MAX_STRIDE) and the
generator's steps run in their batch form, within RAW_STEPS_PER_MS of CPU budget: the tail is
crossed in tens of milliseconds, as the offline program crosses it, instead of in the
corrector's own time. The CPU budget bounds that speed: a raw tail of 28 s at 1 ms takes 0.11 s.

Measured (``python benchmarks/online_governor_bench.py --seed S --n 10``; seed 1 is the one the
method was developed on, 8080, 31337 and 11 gave single cells that were diagnosed; 20261218, 99
and 4242 were not used), governed online / offline program: the bundled cells 1.000-1.001; the
brisk paper layout 1.011 (300 / 500 mm/s, 1 ms), 1.001 (4 ms), 1.057 (600 / 1000 mm/s), 1.051
(brisk-velocity); random plain cells p50 1.001-1.004, max 1.007-1.035; their brisk copies (speeds
x 4) p50 1.021-1.046, p90 1.07-1.14, max 1.11-1.19; on all six seeds (90 random cells) none over 1.3.
Every online row within 95 % of each v and a limit (finite differences, rest before and after);
the written length within 0.4 % of the distance tolerance of the start distance. CPU time per
cycle on the loaded development machine (load 4-11 on 2 cores; the previous method 29-34 us mean,
p99 61-88 us): mean 88-131 us, p50 74-84 us, p99 250-720 us (the tail's cycles, which run up to
RAW_STEPS_PER_MS generator steps), at most about the period at p99 on random brisk cells at 1-2
ms; single cycles of several ms are the calling process's garbage collection (gone with
``gc.disable()``). The CPU budget is the knob: at 128 steps per ms a cell with 28 s of raw tail
at 1 ms took 1.34 x instead of 1.19 x.

Tried on the way (``--seed 1``): linear interpolation between raw rows (each arrival a point
bend, crossed at A / |e|, nearly at rest: brisk paper layout 600 / 1000 mm/s 1.28, random brisk
max 1.96); a time scale of at most 16 raw samples a cycle and one control point per raw sample
(the tail bounded it: 600 / 1000 mm/s 1.71 with 19 s of raw tail); braking with the whole
acceleration share beside the curvature (1.08 x a on a random brisk cell), and with the
landing rule of one step more (it broke the limits where it switched on). The previous method
(a shared pace rate-limited to 2 / s, each robot braked by sqrt(2 a e) near its goal, a settling
rule; its own tried-and-dropped variants were a faster rate, a faster rise, a TCP ramp floor,
the landing offset and a distance look-ahead) measured 1.24 / 1.33 / 1.48 on the brisk paper
layouts, random plain p50 1.29 max 1.48, brisk copies p50 2.50 max 3.13, bounded by ramps of
0.5 s each way and the corrector's settling run in real time; it did not keep the object's
length (up to 26 x the tolerance on a random plain cell).
"""

from __future__ import annotations

import math

#: The governor plans its braking and bends with this share of each acceleration limit ...
PLAN_MARGIN = 0.8
#: ... and writes no row whose finite differences use more than this share of a v or a limit.
CHECK_MARGIN = 0.95
#: The largest time scale (control points per cycle): with the points the stepper adds a cycle
#: it bounds the IK per cycle.
MAX_TIME_SCALE = 64.0
#: The control points (raw rows through the IK) the stepper adds at most per cycle ...
MAX_POINTS = int(2 * MAX_TIME_SCALE) + 4
#: ... and the generator steps it runs for them at most per millisecond of sample time (the
#: CPU budget: batched, about 0.4 ms of each ms on the loaded development machine).
RAW_STEPS_PER_MS = 256
#: Where nothing binds (the settling tail) a control point is taken every few raw samples, up to this.
MAX_STRIDE = 32
#: The braking pass runs once this many new points have gathered (or the output nears the last).
PASS_EVERY = 16
#: Bisection steps for the largest admissible step each cycle.
SEARCH_STEPS = 6
#: Consumed raw samples are dropped in blocks of this many (a loop may run for hours).
TRIM_BLOCK = 256


class Governor:
    """The online re-timing of one raw run: :meth:`append` raw samples, :meth:`advance` a cycle.

    The output follows the uniform quadratic B-spline whose control points are the raw rows
    (the first and the last doubled, so it starts and ends on them): on the raw straight-line
    motion it is the raw path itself, and where the paper's generator bends the joint path (a
    robot stops dead on its goal) the bend is spread over one sample, so it is crossed at
    sqrt(A / |e|) rather than A / |e|. Path parameter s in [i, i + 1] is the piece on control
    points i, i + 1, i + 2: its slope blends h_i and h_i+1 (h_i = P_i+1 - P_i) and its curvature
    is e_i = h_i+1 - h_i.
    """

    def __init__(self, velocity, acceleration, speeds: tuple[float, float], sample_time: float):
        dt = sample_time
        self.v_step = [CHECK_MARGIN * v * dt for v in velocity]  # deg per cycle
        self.a_check = [CHECK_MARGIN * a * dt * dt for a in acceleration]  # deg per cycle^2
        self.a_plan = [PLAN_MARGIN * a * dt * dt for a in acceleration]
        self.reach = tuple(v * dt for v in speeds)  # mm per sample at the programmed speeds
        self.rows: list[tuple] = []  # control points (raw joint rows) from index self.base on
        self.poses: list[tuple] = []  # (pose A in ZA, pose B in ZB) of each
        self.h_cap: list[float] = []  # per control segment i (P_i -> P_i+1): velocity and pace cap
        self.h_alpha: list[float] = []  # per control segment: the path acceleration A / |h|
        self.h_stride: list[int] = []  # per control segment: its raw samples
        self.stride = 1  # raw samples to the next control point
        self.piece_cap: list[float] = []  # per piece i: the largest sigma on it
        self.alpha: list[float] = []  # per piece: the path acceleration, samples / cycle^2
        self.shape: list[tuple] = []  # per piece: each joint's largest |slope| and its |curvature|
        self.brake: list[float] = []  # per piece: the path deceleration left beside its curvature
        self.cap: list[float] = []  # per final point: the caps of the pieces either side
        self.bound: list[float] = []  # per final point: the largest sigma that can still brake
        self.base = 0
        self._dirty = 0  # points finalised since the last braking pass
        self._passed = 0  # the last final point when it ran (path parameter)
        self.ended = False  # the raw run has ended
        self.s = 0.0  # the path parameter (raw samples from the first)
        self.sigma = 0.0  # the last step (raw samples per cycle)

    # --- the raw path ahead -------------------------------------------------------------------

    def append(self, row: tuple, poses: tuple, stride: int = 1) -> None:
        """Add the next raw sample (joints A.jt1..B.jt4 deg, and both poses), ``stride`` raw
        samples after the last one (the stepper runs ``self.stride`` where its budget allows)."""
        if not self.rows:  # the first doubled: the spline starts on it, at rest
            self._add(tuple(row), poses)
        self._add(tuple(row), poses, stride)

    def _add(self, row: tuple, poses: tuple, stride: int = 1) -> None:
        rows = self.rows
        rows.append(row)
        self.poses.append(poses)
        n = len(rows)
        if n == 1:
            return
        h = [q1 - q0 for q0, q1 in zip(rows[-2], row)]
        inv = max(abs(x) / a for x, a in zip(h, self.a_plan))
        self.h_alpha.append(min(MAX_TIME_SCALE, 1.0 / inv) if inv > 0.0 else MAX_TIME_SCALE)
        cap = MAX_TIME_SCALE
        for x, v in zip(h, self.v_step):
            if abs(x) * cap > v:
                cap = v / abs(x)
        (pa0, pb0), (pa1, pb1) = self.poses[-2], poses
        for p0, p1, reach in ((pa0, pa1, self.reach[0]), (pb0, pb1, self.reach[1])):
            step, reach = math.dist(p0[:3], p1[:3]), reach * stride
            if step * cap > reach:  # the pace cap: max(1, programmed / raw speed), per point
                cap = min(cap, max(stride, reach / step))
        self.h_cap.append(cap)
        self.h_stride.append(stride)
        # the stride: doubled while nothing binds at the largest time scale, halved where it does
        if cap >= MAX_TIME_SCALE and self.stride < MAX_STRIDE:
            self.stride *= 2
        elif cap < 0.5 * MAX_TIME_SCALE and self.stride > 1:
            self.stride //= 2
        if n >= 3:  # the piece on the last three control points
            i = n - 3
            bend = MAX_TIME_SCALE
            for q0, q1, q2, a in zip(rows[i], rows[i + 1], row, self.a_plan):
                e = abs(q2 - 2.0 * q1 + q0)
                if e * bend * bend > a:
                    bend = math.sqrt(a / e)
            self.piece_cap.append(min(self.h_cap[i], self.h_cap[i + 1], bend))
            self.alpha.append(min(self.h_alpha[i], self.h_alpha[i + 1]))
            self.shape.append(tuple((max(abs(q1 - q0), abs(q2 - q1)), abs(q2 - 2.0 * q1 + q0))
                                    for q0, q1, q2 in zip(rows[i], rows[i + 1], row)))
            self.brake.append(self.alpha[-1])
            self._finalise(i)

    def _finalise(self, j: int) -> None:
        """Point j's cap is known (the pieces either side); the braking pass from it."""
        pieces = self.piece_cap
        self.cap.append(min(pieces[j - 1], pieces[j]) if j > 0 else pieces[0])
        self.bound.append(0.0)  # the last final point: a stop until more is known
        self._dirty += 1  # the braking pass runs in advance(), every PASS_EVERY points

    def _back(self) -> None:
        """The braking pass back from the last final point until a bound is unchanged (or the
        output's own point is passed)."""
        bound, alpha, brake = self.bound, self.alpha, self.brake
        k = start = len(bound) - 2
        behind = int(self.s) - self.base  # the points the output has passed no longer matter
        while k >= behind and k >= 0:
            cap = min(self._segment_cap(k - 1), self._segment_cap(k))
            after = bound[k + 1] ** 2
            # the deceleration the joints leave beside the curvature's own acceleration, at the
            # largest sigma the piece could have (so at any sigma it has)
            top = min(cap, math.sqrt(after + 2.0 * alpha[k]))
            left = alpha[k]
            for (slope, curvature), a in zip(self.shape[k], self.a_plan):
                if slope > 0.0:
                    left = min(left, max(0.0, a - curvature * top * top) / slope)
            brake[k] = left
            b = min(cap, math.sqrt(after + 2.0 * left))
            if b == bound[k] and k < start:
                return
            bound[k] = b
            k -= 1

    def _segment_cap(self, k: int) -> float:
        """The largest sigma on piece k and its neighbours (a bend is crossed at a steady pace:
        braking and the bend's own acceleration are not both asked for at once)."""
        cap = self.cap
        return min(cap[k], cap[k + 1]) if k >= 0 else cap[0]

    def end(self) -> None:
        """The raw run ended at the last sample appended: the last doubled (and one more point
        past it, so that the piece ending on it is final); the output stops on it."""
        if not self.ended:
            self.ended = True
            self._add(self.rows[-1], self.poses[-1])
            self._add(self.rows[-1], self.poses[-1])
            # the piece onto the end point ends with zero slope: the curve itself stops there, so
            # it is crossed at its own cap (its bend) rather than braked to rest in the path
            # parameter on top of its curvature
            self.bound[-1] = self.piece_cap[len(self.bound) - 2]
            self._dirty = PASS_EVERY

    @property
    def last(self) -> int:
        """The last final point (path parameter): the output's stop for now."""
        return self.base + len(self.cap) - 1

    def _need(self) -> float:
        """The points ahead of the output the next cycle's largest step needs to brake from."""
        if len(self.cap) < 2:
            return math.inf
        k = min(int(self.s) - self.base, len(self.alpha) - 1)
        alpha = self.alpha[k]
        brake = max(min(self.brake[k:k + 2]), 0.25 * alpha)  # what the curvature leaves to brake with
        up = min(MAX_TIME_SCALE, self.sigma + alpha)
        return up * up / (2.0 * brake) + 2.0 * up + 2.0

    def wanted(self) -> bool:
        """Does the horizon need more raw samples (the braking distance, and the points the
        braking pass gathers before it runs)?"""
        return not self.ended and self.last - self.s < self._need() + 2 * PASS_EVERY

    # --- one cycle ------------------------------------------------------------------------------

    def at(self, s: float) -> tuple[tuple, tuple, tuple]:
        """Joints and both poses at path parameter ``s`` (the quadratic B-spline's piece there)."""
        i = min(int(s - self.base), len(self.rows) - 3)
        f = s - self.base - i
        w0, w2 = 0.5 * (1.0 - f) * (1.0 - f), 0.5 * f * f
        w1 = 1.0 - w0 - w2
        mix = lambda x0, x1, x2: tuple(w0 * a + w1 * b + w2 * c for a, b, c in zip(x0, x1, x2))
        (pa0, pb0), (pa1, pb1), (pa2, pb2) = self.poses[i], self.poses[i + 1], self.poses[i + 2]
        rows = self.rows
        return mix(rows[i], rows[i + 1], rows[i + 2]), mix(pa0, pa1, pa2), mix(pb0, pb1, pb2)

    def _brakes(self, s: float, step: float) -> bool:
        """Can the pair still brake to rest in the buffer after a step of ``step`` from ``s``?"""
        x = s + step - self.base
        last = len(self.bound) - 1
        if last < 0:
            return step == 0.0
        if x >= last - 1e-9:
            return x <= last + 1e-9  # the stop is exact only on the last sample
        k = int(x)
        room = math.sqrt(self.bound[k + 1] ** 2 + 2.0 * self.brake[k] * (k + 1 - x))
        return step <= min(room, self._segment_cap(k)) * (1.0 + 1e-12)

    def _fits(self, row, last, v_last) -> bool:
        for q, q0, v0, vm, am in zip(row, last, v_last, self.v_step, self.a_check):
            x = q - q0  # deg per cycle
            if abs(x) > vm or abs(x - v0) > am:
                return False
        return True

    @staticmethod
    def _largest(low: float, high: float, admissible, steps: int = SEARCH_STEPS) -> float:
        """Bisection: the largest step in [low, high] found admissible (``low`` is)."""
        for _ in range(steps):
            mid = 0.5 * (low + high)
            if admissible(mid):
                low = mid
            else:
                high = mid
        return low

    def _usage(self, row, last, v_last) -> float:
        """The largest share of a v or a limit (of the check's margin) the row would use."""
        return max(max(abs(q - q0) / vm, abs(q - q0 - v0) / am)
                   for q, q0, v0, vm, am in zip(row, last, v_last, self.v_step, self.a_check))

    def advance(self, last: list, v_last: list, dt: float) -> float:
        """This cycle's step: the largest the braking bound and the next row's limits allow.

        ``last`` is the last written row, ``v_last`` its velocity (deg/s). Returns the new ``s``.
        """
        # the pass costs the braking distance in points (every bound near the end rises with it),
        # so it runs every PASS_EVERY points, or sooner where the output nears its last end:
        # until then the bounds it left (braking to a nearer stop) are lower, so still safe
        if self._dirty >= PASS_EVERY or (self._dirty and self._passed - self.s < self._need()):
            self._back()
            self._dirty, self._passed = 0, self.last
        s, sigma = self.s, self.sigma
        end = self.last
        v0 = [v * dt for v in v_last]
        k = min(max(int(s) - self.base, 0), len(self.alpha) - 1)
        alpha = self.alpha[k] if k >= 0 else 0.0
        top = max(0.0, min(end - s, MAX_TIME_SCALE, sigma + alpha))

        def fits(step: float) -> bool:
            row = self.at(s + step)[0]
            if not self._fits(row, last, v0):
                return False
            x = s + step
            if x >= end - 1e-9:  # onto the last final point: the row after may be the same (rest)
                return step == 0.0 or self._fits(row, row, [q0 - q for q, q0 in zip(row, last)])
            if self.ended and x > end - 1.0:  # in the piece onto the end: the landing must fit next
                goal = self.at(end)[0]
                v1 = [q - q0 for q, q0 in zip(row, last)]
                return self._fits(goal, row, v1) and self._fits(goal, goal, [q0 - q for q, q0 in zip(goal, row)])
            return True

        brakes = lambda step: self._brakes(s, step)
        if top <= 0.0:
            step = 0.0
        elif brakes(top) and fits(top):
            step = top
        else:
            # the largest step the braking bound allows (the smaller, the easier) ...
            if brakes(top):
                most = top
            else:  # bracketed near sigma, so the bisection's resolution is a share of alpha
                floor = max(0.0, min(top, sigma - 4.0 * alpha))
                most = self._largest(floor, top, brakes, 2 * SEARCH_STEPS) if brakes(floor) else \
                    self._largest(0.0, floor, brakes, 2 * SEARCH_STEPS)
            if fits(most):
                step = most
            else:  # ... and the largest step below it the row's limits allow (an interval about sigma)
                low = next((c for c in (sigma, sigma - 0.25 * alpha, sigma - 0.5 * alpha, sigma - alpha,
                                        sigma - 2.0 * alpha, sigma - 4.0 * alpha, 0.0)
                            if 0.0 <= c <= most and fits(c)), None)
                if low is not None:
                    step = self._largest(low, most, fits)
                else:  # no step keeps every limit: the one that breaks them least
                    steps = [max(0.0, min(most, sigma - m * alpha)) for m in (0.0, 0.5, 1.0, 2.0, 4.0)]
                    step = min(steps, key=lambda c: self._usage(self.at(s + c)[0], last, v0))
        if end - (s + step) < 1e-9 and self.ended:
            step = end - s
        self.s, self.sigma = s + step, step
        self._trim()
        return self.s

    @property
    def time_scale(self) -> float:
        """Raw samples the output advanced in the last cycle (about: the stride where it is)."""
        k = min(max(int(self.s) - self.base, 0), len(self.h_stride) - 1)
        return self.sigma * (self.h_stride[k] if k >= 0 else 1)

    @property
    def done(self) -> bool:
        return self.ended and self.s >= self.last

    def _trim(self) -> None:
        used = int(self.s) - self.base
        if used > 2 * TRIM_BLOCK:
            for name in ("rows", "poses", "h_cap", "h_alpha", "h_stride", "piece_cap", "alpha", "shape", "brake", "cap", "bound"):
                del getattr(self, name)[:TRIM_BLOCK]
            self.base += TRIM_BLOCK
