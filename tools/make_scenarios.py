"""Write the built-in scenarios (pose traces) into src/chahan/data/scenarios/.

Run from the repository root: ``python tools/make_scenarios.py``. The CSVs are committed;
this script is how they were made, so a change to one is a change here.
Pose form: t [s], roll, pitch [rad] (chahan.Control.from_roll_pitch), ax, ay, az [m/s^2].
"""

import math
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent.parent / "src" / "chahan" / "data" / "scenarios"
RATE = 50.0  # samples per second


def smooth(t, t0, t1, v0, v1):
    """v0 before t0, v1 after t1, a smoothstep between."""
    s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return v0 + (v1 - v0) * s * s * (3 - 2 * s)


def keyframes(t, frames):
    """Piecewise smoothstep through (time, value) keyframes."""
    out = np.full_like(t, frames[0][1])
    for (t0, v0), (t1, v1) in zip(frames, frames[1:]):
        out = np.where(t >= t0, smooth(t, t0, t1, v0, v1), out)
    return out


def write(name, description, t, roll, pitch, ax=None, ay=None, az=None):
    zero = np.zeros_like(t)
    ax, ay, az = (zero if v is None else v for v in (ax, ay, az))
    lines = [f"# description: {description}", "# made by: tools/make_scenarios.py", "t,roll,pitch,ax,ay,az"]
    for row in zip(t, roll, pitch, ax, ay, az):
        lines.append(",".join(f"{v:.6g}" for v in row))
    (OUT / f"{name}.csv").write_text("\n".join(lines) + "\n")


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    d = math.radians
    t = np.arange(0, 5 + 1e-9, 1 / RATE)
    write("rest", "the pan held flat and still for 5 s", t, 0 * t, 0 * t)

    t = np.arange(0, 8 + 1e-9, 1 / RATE)
    roll = keyframes(t, [(0.5, 0), (1.0, d(20)), (3.0, d(20)), (4.0, d(-20)), (6.0, d(-20)), (7.0, 0)])
    write("tilt-left-right", "20 deg to the left (rice runs left), then 20 deg to the right, then flat", t, roll, 0 * t)

    t = np.arange(0, 5 + 1e-9, 1 / RATE)
    roll = keyframes(t, [(0.2, 0), (0.5, d(-25)), (2.5, d(-25)), (2.65, d(25))])
    write("tilt-reverse", "25 deg right until the rice rests at the rim, then a fast (0.15 s) reversal to 25 deg left",
          t, roll, 0 * t)

    t = np.arange(0, 6 + 1e-9, 1 / RATE)
    roll = keyframes(t, [(0.2, 0), (0.6, d(-12)), (5.5, d(-12)), (6.0, 0)])
    envelope = keyframes(t, [(0.5, 0), (1.0, 1), (5.0, 1), (5.5, 0)])
    ax = 14.0 * envelope * np.sin(2 * math.pi * 3.0 * t)
    write("shake", "a 12 deg tilt to the right while the pan is shaken left and right at 3 Hz (14 m/s^2)",
          t, roll, 0 * t, ax=ax)

    t = np.arange(0, 6 + 1e-9, 1 / RATE)
    roll = keyframes(t, [(0.2, 0), (1.0, d(-35)), (5.0, d(-35)), (5.8, 0)])
    envelope = keyframes(t, [(1.0, 0), (1.5, 1), (4.5, 1), (5.0, 0)])
    ax = 12.0 * envelope * np.sin(2 * math.pi * 4.0 * t)
    ay = 8.0 * envelope * np.sin(2 * math.pi * 4.0 * t + 1.0)
    write("spill", "tilted 35 deg to the right and shaken hard: rice spills over the right rim",
          t, roll, 0 * t, ax=ax, ay=ay)

    t = np.arange(0, 8 + 1e-9, 1 / RATE)
    amp = keyframes(t, [(0.0, 0), (1.0, d(22)), (7.0, d(22)), (8.0, 0)])
    phase = 2 * math.pi * 0.5 * t
    write("slosh", "the tilt circles the pan at 22 deg, one turn every 2 s", t, amp * np.cos(phase), amp * np.sin(phase))

    t = np.arange(0, 12 + 1e-9, 1 / RATE)
    frames = [(0.2, 0.0), (0.5, d(-28))]
    for k in range(1, 10):
        frames += [(1.2 * k, frames[-1][1]), (1.2 * k + 0.15, d(28) * (1 if k % 2 else -1))]
    write("reversals", "fast reversals of a 28 deg tilt every 1.2 s: keeps lumps alive (the benchmark's input)",
          t, keyframes(t, frames), 0 * t)

    t = np.arange(0, 12 + 1e-9, 1 / RATE)
    roll = keyframes(t, [(0.0, 0), (0.6, d(-10))])
    envelope = keyframes(t, [(0.5, 0), (1.0, 1)])
    write("bench", "a 10 deg tilt shaken left and right at 3 Hz (9 m/s^2) for 12 s: keeps 90-100 lumps alive "
          "at every grid size (the benchmark's input)", t, roll, 0 * t, ax=9.0 * envelope * np.sin(2 * math.pi * 3.0 * t))

    t = np.arange(0, 20 + 1e-9, 1 / RATE)
    roll = keyframes(t, [(0.5, 0), (1.2, d(22)), (3.0, d(22)), (3.2, d(-22)), (5.0, d(-22)), (5.7, 0),
                         (11.5, 0), (12.3, d(-38)), (17.5, d(-38)), (18.5, 0)])
    slosh = keyframes(t, [(6.0, 0), (6.5, d(20)), (10.5, d(20)), (11.0, 0)])
    phase = 2 * math.pi * 0.6 * (t - 6.0)
    roll = roll + slosh * np.cos(phase)
    pitch = slosh * np.sin(phase)
    envelope = keyframes(t, [(13.0, 0), (13.5, 1), (16.5, 1), (17.0, 0)])
    ax = 12.0 * envelope * np.sin(2 * math.pi * 4.0 * t)
    ay = 8.0 * envelope * np.sin(2 * math.pi * 4.0 * t + 1.0)
    write("demo", "the demo: tilt left, a fast reversal, sloshing circles, then a steep shaken spill to the right",
          t, roll, pitch, ax=ax, ay=ay)


if __name__ == "__main__":
    main()
