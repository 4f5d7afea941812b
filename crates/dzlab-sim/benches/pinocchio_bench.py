#!/usr/bin/env python3
"""Times Pinocchio (from Python, `pip install pin`) on the arms and the closed loop of
`crates/dzlab-sim/benches/chain.rs`, so the dzlab figures can be compared within one run:

    python3 -m venv /tmp/pin && /tmp/pin/bin/pip install pin numpy
    /tmp/pin/bin/python crates/dzlab-sim/benches/pinocchio_bench.py
    cargo bench -p dzlab-sim --bench chain

Per-call figures include the Python call overhead (about 1-2 us per call); the issue's C++ figures
(Pinocchio 4.1, -O3 -march=native) are not measured here. The closed loop mirrors
`pd_loop_7dof_20s_1khz`: 20 s at 1 kHz, PD with gravity compensation, one RK4 step (4 ABA) per
period, armature as in the fixtures, every sample recorded.
"""
import os
import time

import numpy as np
import pinocchio as pin

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))
ARMATURE_7 = [0.1, 0.1, 0.05, 0.05, 0.02, 0.02, 0.01]


def per_call(f, states, repeats=5, calls=20000):
    best = float("inf")
    n = len(states)
    for _ in range(repeats):
        t0 = time.perf_counter()
        for k in range(calls):
            f(*states[k % n])
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


def algorithms(urdf, label):
    model = pin.buildModelFromUrdf(os.path.join(ROOT, urdf))
    data = model.createData()
    rng = np.random.default_rng(1)
    states = [(rng.uniform(-3, 3, model.nq), rng.uniform(-2, 2, model.nv), rng.uniform(-5, 5, model.nv)) for _ in range(64)]
    r = per_call(lambda q, v, a: pin.rnea(model, data, q, v, a), states)
    b = per_call(lambda q, v, a: pin.aba(model, data, q, v, 10 * a), states)
    c = per_call(lambda q, v, a: pin.crba(model, data, q), states)
    print(f"{label}: rnea {r * 1e6:.3f} us   aba {b * 1e6:.3f} us   crba {c * 1e6:.3f} us   (Python per call)")


def pd_loop():
    model = pin.buildModelFromUrdf(os.path.join(ROOT, "models/iiwa14_class.urdf"))
    model.armature[:] = np.array(ARMATURE_7)
    data = model.createData()
    kp = np.array([300.0, 300.0, 150.0, 150.0, 50.0, 30.0, 10.0])
    kd = np.array([30.0, 30.0, 15.0, 15.0, 5.0, 3.0, 1.0])
    w = 1.0 + 0.1 * np.arange(7)
    h, n = 1e-3, 20000
    q, v = np.zeros(7), np.zeros(7)
    trace = np.empty((n + 1, 1 + 5 * 7))
    zero = np.zeros(7)
    t0 = time.perf_counter()
    for k in range(n + 1):
        t = k * h
        qr, vr = 0.2 + 0.5 * np.sin(w * t), 0.5 * w * np.cos(w * t)
        u = kp * (qr - q) + kd * (vr - v) + pin.computeGeneralizedGravity(model, data, q)
        trace[k, 0] = t
        trace[k, 1:] = np.concatenate([q, v, qr, u, u])
        if k == n:
            break
        k1v = pin.aba(model, data, q, v, u).copy(); k1q = v
        k2v = pin.aba(model, data, q + 0.5 * h * k1q, v + 0.5 * h * k1v, u).copy(); k2q = v + 0.5 * h * k1v
        k3v = pin.aba(model, data, q + 0.5 * h * k2q, v + 0.5 * h * k2v, u).copy(); k3q = v + 0.5 * h * k2v
        k4v = pin.aba(model, data, q + h * k3q, v + h * k3v, u).copy(); k4q = v + h * k3v
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    dt = time.perf_counter() - t0
    assert np.all(np.isfinite(q)) and zero.shape == (7,)
    print(f"7-DOF PD loop, 20 s at 1 kHz (RK4, 4 ABA + 1 gravity per tick): {dt * 1e3:.1f} ms (Python + Pinocchio)")
    print(f"  final q = {np.round(q, 6).tolist()}")


if __name__ == "__main__":
    print(f"pinocchio {pin.__version__}, numpy {np.__version__}")
    algorithms("models/mh24_class.urdf", "6-DOF mh24_class")
    algorithms("models/iiwa14_class.urdf", "7-DOF iiwa14_class")
    pd_loop()
