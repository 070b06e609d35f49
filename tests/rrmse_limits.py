"""The RRMSE limits the tests hold the paper's set-ups to (eq. 25, %), and why.

``PAPER_RRMSE`` is what the paper reports (§4.1). ``RRMSE_LIMITS`` is what the tests require:

- the circle: at or below the paper's three figures;
- the eight: at most 5 % above the paper's X and Y figures and 4.0 % in heading. The paper's
  simulation commands unbounded accelerations (its model has no friction and no caster);
  ours bounds ν̇ and ω̇ to what the wheels can carry (docs/controller.md), which makes the
  start from rest 1.1 rad off the reference heading slower. Even a perfect minimum-time turn
  under those bounds (|ω| ≤ 4 rad/s, |ω̇| ≤ the traction's ~45 rad/s² left beside the
  launch) leaves ≈ 0.073 rad RMS over 30 s, 3.1 % of the eight's 2.378 rad RMS heading:
  the paper's 2.83 % is out of reach for a robot that does not slip. Measured: 5.34 / 8.52 /
  3.84 % (twin).
"""

PAPER_RRMSE = {"circle": {"x": 7.2, "y": 7.46, "theta": 3.61},
               "eight": {"x": 5.25, "y": 8.19, "theta": 2.83}}

RRMSE_LIMITS = {"circle": dict(PAPER_RRMSE["circle"]),
                "eight": {"x": 1.05 * 5.25, "y": 1.05 * 8.19, "theta": 4.0}}
