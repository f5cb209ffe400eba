"""Imported once by the pool's forkserver (never by anything else): check one tiny cell so that
every worker forked from it starts warm.

A fresh process pays for its first check far more than for the next (lazy imports inside
scipy and casadi, first-call set-up): about half a second here, on every worker and on
every replacement after a timeout. Paid once in the forkserver, it is inherited by fork.
"""

from coordmotion.planner.sweep.point import run_point

_TINY_CELL = {  # a 30 mm move of both robots together: a go with a re-timed program in ~0.1 s
    "sample_time": 0.002,
    "max_duration": 5.0,
    "frames": {"b_in_a": [800.0, -600.0, 0.0]},
    "robots": {
        name: {"model": "zd130s", "task_frame": frame, "start": [0.0, 0.0, 100.0, 0.0],
               "goal": [30.0, 0.0, 100.0], "speed": 100.0, "gain": 20.0, "integral_time": 0.2}
        for name, frame in (("A", [1800.0, -200.0, 1100.0, 0.0]), ("B", [2000.0, 400.0, 1100.0, 180.0]))
    },
}

run_point(0, _TINY_CELL, "(warm-up cell)", "warm-up")
