import pytest

from chahan.app.clock import StepClock

DT = 1.0 / 60.0


def test_steps_follow_the_wall_clock_not_the_frame_rate():
    for fps in (20, 60, 144, 240):
        clock = StepClock(DT)
        steps = sum(clock.advance(1.0 / fps) for _ in range(fps * 2))
        assert abs(steps - 120) <= 1
        assert not clock.behind


def test_a_long_frame_is_capped_and_reported():
    clock = StepClock(DT, max_steps=5)
    assert clock.advance(1.0) == 5
    assert clock.behind
    assert clock.dropped == pytest.approx(1.0 - 5 * DT, abs=DT)
    assert clock.real_time_fraction < 0.2


def test_pause_forgets_the_time_owed():
    clock = StepClock(DT)
    clock.advance(0.5 * DT)
    clock.pause()
    assert clock.advance(0.6 * DT) == 0


def test_bad_clock_is_refused():
    with pytest.raises(ValueError):
        StepClock(0.0)


def test_a_limit_takes_fewer_steps_and_drops_the_rest():
    clock = StepClock(DT)
    assert clock.advance(4 * DT + 1e-9, limit=1) == 1
    assert clock.behind and clock.dropped == pytest.approx(3 * DT)
    assert clock.advance(DT + 1e-9, limit=1) == 1  # nothing owed from before: no spiral
    assert StepClock(DT).advance(2 * DT + 1e-9, limit=20) == 2  # a limit above the steps owed changes nothing
