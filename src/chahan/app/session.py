"""The interactive app's state, independent of the window library: one simulation, one input
device, the camera, the HUD and the keys. The window (``chahan.app.window``) feeds it events
and wall time and asks it to draw; tests drive it directly.

Keys (names as the window reports them): 1/2/3/4 switch the model live (the rice carries
over), R resets, Space pauses, O toggles the model overlay, C resets the camera, H hides the
help, F5 toggles recording, Escape quits. Arrows, W/A/S/D and the left-button drag go to the
keyboard/mouse device through its :class:`~chahan.devices.keyboard.InputState`.
"""

from __future__ import annotations

import math
import time
from collections import deque

import numpy as np

from chahan.app.clock import StepClock
from chahan.control import Control
from chahan.devices.base import Device, DeviceLost
from chahan.devices.keyboard import InputState, KeyboardDevice
from chahan.devices.tossing import FLICK_SPEED, TossGesture, Tosser
from chahan.errors import UserError
from chahan.render.camera import OrbitCamera
from chahan.render.frame import FrameView
from chahan.render.renderer import OVERLAY_LEGEND
from chahan.simulation import MODELS, Simulation

__all__ = ["Session", "ScriptedDevice", "CONTROLS_HELP", "hud_volume_lines"]

CONTROLS_HELP = ("arrows tilt · W/A/S/D push · T or an upward flick toss · left-drag tilt · right-drag orbit · "
                 "wheel zoom · 1-4 model · R reset · Space pause · O overlay · C camera · F5 record · H help · Esc quit")
# Where the teacher's ghost pan stands, beside the learner's (world, from the learner's rest) [m].
TEACHER_OFFSET = np.array([0.30, 0.0, -0.08])
# Devices whose Controls are already what to step with (a replay, the demo's script): their
# tosses are counted for the HUD, never added again.
_REPLAYING = ("trace", "scripted")
# Devices whose own motion is not a cook's gesture (a push and an arrow would read as one).
_NO_GESTURE = ("keyboard", "mouse")
WHITE, GREY, YELLOW, RED, GREEN = (235, 235, 235), (170, 170, 170), (255, 220, 90), (255, 110, 90), (140, 230, 140)


class ScriptedDevice(Device):
    """Plays a trace's controls, one per step, looping (the demo before the user takes over)."""

    kind = "scripted"

    def __init__(self, trace, dt: float, name: str = "demo script"):
        self.name = name
        self._controls = list(trace.controls(dt))
        self._k = 0

    @property
    def status(self) -> str:
        return f"playing {self._k / max(1, len(self._controls)) * 100:.0f} %"

    def poll(self, dt: float) -> Control:
        c = self._controls[self._k % len(self._controls)]
        self._k += 1
        return c


def tilt_text(sim: Simulation) -> str:
    """The pan's tilt and the apparent gravity's against its normal: they part when the pan is
    shaken (held at 35 deg and shaken, the apparent gravity's can read 8 deg)."""
    beta, _ = sim.control.tilt(sim.config.sim.gravity)
    return f"pan tilt {math.degrees(sim.control.pan_tilt()):4.1f}° (g_app {math.degrees(beta):4.1f}°)"


def _raw_recording(device) -> bool:
    """A controller's raw readings replayed (``chahan record``): its gestures toss, as they did live."""
    trace = getattr(device, "trace", None)
    return trace is not None and trace.kind == "accelerometer"


def toss_text(gesture: TossGesture) -> str:
    """The HUD's toss line: the rhythm against the chefs' (Ko & Hu 2020: 2.7 +- 0.3 Hz)."""
    rate = gesture.rate()
    rhythm = "-" if rate is None else f"{rate:.1f}"
    return f"tosses {gesture.count} · rhythm {rhythm} /s (chefs 2.7 ± 0.3)"


def doneness_text(sim: Simulation) -> str:
    """The HUD's cooking line (grains model): the portion's doneness spread and burnt fraction."""
    b = sim.doneness()
    lo, mid, hi = np.percentile(b, [10, 50, 90])
    burnt = float(sim.engine.burnt().mean())
    hottest = float(sim.temperatures().max())
    return (f"doneness {mid:.2f} (10-90 %: {lo:.2f}-{hi:.2f}) · burnt {burnt * 100:.1f} % · hottest grain "
            f"{hottest:.0f} °C · pan {sim.config.heat.pan_temperature:.0f} °C")


def hud_volume_lines(sim: Simulation) -> str:
    v = sim.volumes()
    if sim.model == "grains":
        c = sim.counts()
        return (f"grains {c['grains']}: {c['grains_in_pan']} in the pan, {c['grains_in_flight']} flying, "
                f"{c['grains_landed']} landed   rice in pan {v['base'] * 1e6:6.1f} cm³")
    lumps = sim.lumps()
    spilled = sum(1 for lump in lumps if lump.get("state") == "spilled")
    return (f"lumps {len(lumps)} ({spilled} spilled)   rice in pan {v['base'] * 1e6:6.1f} cm³   "
            f"spilled {v['spilled'] * 1e6:5.1f} cm³")


class Session:
    """The app loop's state. ``update(elapsed)`` steps the simulation by the wall clock;
    ``frame_view()`` is what to draw; ``hud_lines()`` what the HUD says."""

    def __init__(self, sim: Simulation, device: Device, input_state: InputState | None = None,
                 keyboard: KeyboardDevice | None = None, camera: OrbitCamera | None = None,
                 handover: bool = False):
        self.sim = sim
        self.config = sim.config
        self.input = input_state if input_state is not None else InputState()
        self.keyboard = keyboard if keyboard is not None else KeyboardDevice(self.input)
        self.device = device
        self.camera = camera or OrbitCamera()
        self.clock = StepClock(sim.config.sim.dt)
        self.paused = False
        self.overlay = False
        self.show_help = True
        self.quit = False
        self.handover = handover          # the demo: give the pan to the user on the first input
        self._handover_events = self.input.events
        self.recorder = None
        self.exit_at_end = False          # quit when a replayed trace (device.ended) is over
        self.setup = None                 # called with every fresh Simulation (reset, F5): ingredients
        self._message = ""
        self._message_until = 0.0
        self._frame_times: deque[float] = deque(maxlen=120)
        self.all_frame_times: list[float] = []   # [s] every frame's wall time, for the summary
        self._step_times: deque[tuple[float, int]] = deque()
        self._last_frame = None
        self.frame_count = 0
        self.steps_taken = 0
        self.observers: list = []         # called as f(session, control) after every step (a lesson)
        self.hud_extra: list = []         # called as f(session) -> (text, colour) or None, for the HUD
        self.teacher = None               # a Device replaying an expert's trace, drawn as a ghost pan
        self.teacher_control: Control | None = None
        self.gesture = TossGesture(sim.config.sim.dt)  # the toss rhythm on the HUD
        self.tosser = Tosser(sim.config)
        self._drag_y = 0.0
        self._flicking = False

    # --- messages --------------------------------------------------------------------
    def say(self, text: str, seconds: float = 4.0) -> None:
        self._message = text
        self._message_until = time.perf_counter() + seconds

    @property
    def message(self) -> str:
        return self._message if time.perf_counter() < self._message_until else ""

    # --- input -----------------------------------------------------------------------
    def on_key(self, name: str) -> None:
        """A key went down (the window reports names: '1', 'r', 'space', 'escape', 'f5', 'left'...)."""
        if name in ("1", "2", "3", "4"):
            self.switch_model(MODELS[int(name) - 1])
        elif name == "r":
            self.reset()
        elif name == "space":
            self.paused = not self.paused
            self.clock.pause()
            self.say("paused (Space resumes)" if self.paused else "running")
        elif name == "o":
            self.overlay = not self.overlay
        elif name == "c":
            self.camera.reset()
        elif name == "h":
            self.show_help = not self.show_help
        elif name == "f5":
            self.toggle_recording()
        elif name == "t":
            self.toss()
        elif name == "escape":
            self.quit = True

    def toss(self) -> None:
        """Toss once (T, a flick): Ko & Hu's toss added to the pan's motion (chahan.devices.tossing)."""
        if getattr(self.device, "kind", "") in _REPLAYING:
            return  # a replay's tosses are in its trace
        self.tosser.toss()
        self.gesture.note(self.gesture.time)

    def switch_model(self, model: str) -> None:
        """Switch live; the rice carries over (Simulation.set_model). A model that is not built
        yet is reported on the HUD; the current one keeps running. A recording stops first:
        a trace replays one model."""
        self.stop_recording()
        try:
            self.sim.set_model(model)
        except UserError as err:
            self.say(str(err), 6.0)
            return
        self.say(f"model: {model} (the rice carried over)")

    def reset(self) -> None:
        self.stop_recording()
        model = self.sim.model
        try:
            self.sim = self._fresh(model)
        except UserError as err:
            self.say(str(err), 6.0)
            return
        self.clock.pause()
        self.say("reset: fresh rice")

    def _fresh(self, model: str) -> Simulation:
        sim = Simulation(self.config, model)
        if self.setup is not None:
            self.setup(sim)
        return sim

    def toggle_recording(self) -> None:
        """F5: start recording from fresh rice (so the trace replays bit for bit from the
        initial state), or stop and say where the trace is (chahan.devices.recording)."""
        if self.recorder is not None:
            self.stop_recording()
            return
        from chahan.devices.recording import Recorder

        model = self.sim.model
        try:
            self.sim = self._fresh(model)
            self.recorder = Recorder(None, model=model, seed=self.config.noise.seed, dt=self.config.sim.dt,
                                     device=getattr(self.device, "kind", "device"), config=self.config)
        except (UserError, OSError) as err:
            self.say(f"cannot record: {err}")
            return
        self.clock.pause()
        self.say("recording from fresh rice (F5 stops)")

    def stop_recording(self) -> None:
        if self.recorder is None:
            return
        path = self.recorder.close()
        self.recorder = None
        self.say(f"recording saved: {path}", 10.0)

    def _maybe_hand_over(self) -> None:
        if self.handover and self.input.events != self._handover_events:
            self.handover = False
            self.keyboard.set_pose(self.sim.control)
            self.device = self.keyboard
            self.say("your pan now: arrows tilt, W/A/S/D push, drag tilts")

    # --- time ------------------------------------------------------------------------
    def poll(self) -> Control:
        """This step's Control: the device's, with the tosses asked for added (not to a replay)."""
        control = self._poll_device()
        kind = getattr(self.device, "kind", "")
        gesture = self.gesture.observe(control, recognise=kind not in _NO_GESTURE)
        if kind in _REPLAYING and not _raw_recording(self.device):
            return control
        if gesture:
            self.tosser.toss()
        self._flick()
        if self.tosser.hold("t" in self.input.held):
            self.gesture.note(self.gesture.time)
        return self.tosser.apply(control)

    def _flick(self) -> None:
        """A left-button drag moving up faster than FLICK_SPEED tosses (once per flick)."""
        dt = self.config.sim.dt
        y = self.input.drag_y if self.input.dragging else 0.0
        speed = (y - self._drag_y) / dt if self.input.dragging else 0.0
        self._drag_y = y
        if speed > FLICK_SPEED and not self._flicking:
            self._flicking = True
            self.toss()
        elif speed < 0.5 * FLICK_SPEED:
            self._flicking = False

    def _poll_device(self) -> Control:
        dt = self.config.sim.dt
        try:
            return self.device.poll(dt)
        except DeviceLost as err:
            lost = self.device
            self.device = self.keyboard
            self.keyboard.set_pose(self.sim.control)
            try:
                lost.close()
            except Exception:  # noqa: BLE001 - a lost device may fail to close; the keyboard goes on
                pass
            self.say(f"{lost.name} lost ({err}); the keyboard has the pan", 8.0)
            return self.keyboard.poll(dt)

    def update(self, elapsed: float, drawn: bool = True, limit: int | None = None) -> int:
        """Advance by ``elapsed`` [s] of wall time; returns the steps taken. ``drawn``: a frame
        was drawn since the last call (False for the closing call, which only times the last).
        ``limit``: at most this many steps (StepClock.advance), the rest of the time dropped."""
        now = time.perf_counter()
        if self._last_frame is not None:
            self._frame_times.append(now - self._last_frame)
            self.all_frame_times.append(now - self._last_frame)
        self._last_frame = now
        self.frame_count += int(drawn)
        self._maybe_hand_over()
        steps = 0 if (self.paused or self.quit) else self.clock.advance(elapsed, limit)
        taken = 0
        for _ in range(steps):
            if self.exit_at_end and getattr(self.device, "ended", False):
                self.quit = True  # a replayed trace is over: stop on its last step, exactly
                break
            taken += 1
            control = self.poll()
            if self.recorder is not None:
                control = self.recorder.record(control)  # step with the row as written: exact replay
            self.sim.step(control)
            if self.teacher is not None:
                self.teacher_control = self.teacher.poll(self.config.sim.dt)
            for observe in self.observers:
                observe(self, control)
        steps = taken
        self.steps_taken += steps
        self._step_times.append((now, steps))
        while self._step_times and now - self._step_times[0][0] > 1.0:
            self._step_times.popleft()
        return steps

    def steps(self, count: int) -> None:
        """Take ``count`` steps regardless of the clock (headless rendering)."""
        for _ in range(count):
            self.sim.step(self.poll())
        self.steps_taken += count

    # --- what to show ----------------------------------------------------------------
    def frame_view(self) -> FrameView:
        offset = getattr(self.device, "offset", None)
        view = FrameView.from_simulation(self.sim, pan_offset=offset, overlay=self.overlay)
        if self.teacher_control is not None:
            c = self.teacher_control
            home = np.array([0.0, self.config.pan.height_above_counter, 0.0]) + TEACHER_OFFSET
            view.ghost = (c.orientation, home + (c.position if c.position is not None else 0.0))
        return view

    @property
    def fps(self) -> float:
        if len(self._frame_times) < 2:
            return 0.0
        return len(self._frame_times) / sum(self._frame_times)

    @property
    def steps_per_second(self) -> float:
        if len(self._step_times) < 2:
            return 0.0
        span = self._step_times[-1][0] - self._step_times[0][0]
        return sum(s for _, s in list(self._step_times)[1:]) / span if span > 0 else 0.0

    def hud_lines(self) -> list[tuple[str, tuple[int, int, int]]]:
        sim = self.sim
        frame_ms = 1000.0 / self.fps if self.fps > 0 else 0.0
        lines = [(f"chahan · model {sim.model} · n = {sim.grid.rings} ({sim.grid.vertex_count} vertices)", WHITE),
                 (f"FPS {self.fps:5.1f} ({frame_ms:4.1f} ms)   simulation {self.steps_per_second:5.1f} steps/s "
                  f"(dt {self.config.sim.dt * 1000:.1f} ms)   t {sim.time:6.1f} s   {tilt_text(sim)}", WHITE)]
        if self.paused:
            lines.append(("PAUSED", YELLOW))
        elif self.clock.behind:
            lines.append((f"this machine cannot keep up: the simulation runs at "
                          f"{self.clock.real_time_fraction * 100:.0f} % of real time", RED))
        lines.append((hud_volume_lines(sim), WHITE))
        if self.gesture.count:
            lines.append((toss_text(self.gesture), WHITE))
        if sim.model == "grains":
            lines.append((doneness_text(sim), WHITE))
        rec = "   ● REC" if self.recorder else ""
        if getattr(self.device, "using_keyboard", False):
            # A controller asked for and missing: its name says so; the reasons went to the terminal.
            lines.append((f"input: {self.device.name}{rec}", YELLOW))
        else:
            lines.append((f"input: {self.device.name} ({getattr(self.device, 'status', 'ok')}){rec}", GREEN))
        for extra in self.hud_extra:
            line = extra(self)
            if line is not None:
                lines.append(line)
        if self.message:
            lines.append((self.message, YELLOW))
        if self.show_help:
            lines.append((CONTROLS_HELP, GREY))
        return lines

    def legend_lines(self) -> list[tuple[str, tuple[int, int, int]]]:
        out = [("model overlay (O)", WHITE)]
        for text, rgba in OVERLAY_LEGEND:
            out.append(("■ " + text, tuple(int(255 * c) for c in rgba[:3])))
        ov = self.sim.overlay()
        out.append((f"travel a {ov['travel'] * 1000:5.1f} mm  bump b {ov['bump'] * 1000:4.2f} mm"
                    f"  noise condition {'yes' if ov['noise_condition'] else 'no'}", WHITE))
        counts = self.sim.counts()
        if counts.get("surface_particles"):
            out.append((f"surface particles {counts['surface_particles']}, in contact tests "
                        f"{counts['surface_particles_in_contact_tests']}", WHITE))
        return out

    def frame_time_summary(self) -> dict[str, float]:
        t = np.array(self.all_frame_times) * 1000.0
        if len(t) == 0:
            return {"frames": self.frame_count}
        return {"frames": self.frame_count, "mean_ms": float(t.mean()), "median_ms": float(np.median(t)),
                "p95_ms": float(np.percentile(t, 95)), "max_ms": float(t.max()), "fps": float(1000.0 / t.mean()),
                "steps": self.steps_taken, "dropped_s": self.clock.dropped}
