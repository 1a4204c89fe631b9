"""Predict a robot's motion with the exact arc of the paper's eq. (4).

Run: python examples/01_predict.py
"""

import math

import formation_cpp as fc

pose = fc.Pose2(x=0.0, y=0.0, theta=0.0)
# A quarter circle of radius 1 m: v = 0.5 m/s, omega = 0.5 rad/s for pi seconds.
end = fc.predict(pose, fc.Twist2(v=0.5, omega=0.5), math.pi)
print(f"after a quarter circle: x={end.x:.6f} m, y={end.y:.6f} m, "
      f"theta={math.degrees(end.theta):.3f} deg")
assert abs(end.x - 1.0) < 1e-12 and abs(end.y - 1.0) < 1e-12

# A velocity sequence, each held for one 0.1 s period (piecewise constant, eq. 3).
seq = [fc.Twist2(0.3, w) for w in (0.0, 0.2, 0.4, 0.2, 0.0)]
for i, p in enumerate(fc.rollout(pose, seq, 0.1), 1):
    print(f"t={0.1 * i:.1f} s  x={p.x:.4f}  y={p.y:.5f}  theta={p.theta:.3f}")
