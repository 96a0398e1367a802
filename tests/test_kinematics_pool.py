"""The markers' fits shared among threads give the numbers of one thread."""

from __future__ import annotations

import threading
from unittest import mock

import numpy as np
import pytest

from myochain.kinematics import estimate_kinematics, pool


def test_results_keep_their_order_and_nested_maps_stay_in_their_thread() -> None:
    seen: list[str] = []

    def inner(i: int) -> int:
        seen.append(threading.current_thread().name)
        return 10 * i

    def outer(i: int) -> list[int]:
        out = pool.map_threads(inner, 3, pool.MIN_SAMPLES)
        return [i + v for v in out]

    with mock.patch.object(pool, "cores", lambda: 2):
        res = pool.map_threads(outer, 4, pool.MIN_SAMPLES)
    assert res == [[i + 10 * j for j in range(3)] for i in range(4)]
    # Every inner call ran in a worker of the outer map (none started threads of its own).
    assert len(set(seen)) <= 2 and threading.main_thread().name not in seen


def test_short_records_and_one_core_run_in_the_callers_thread() -> None:
    names: list[str] = []
    fn = lambda i: names.append(threading.current_thread().name)  # noqa: E731
    with mock.patch.object(pool, "cores", lambda: 2):
        pool.map_threads(fn, 3, pool.MIN_SAMPLES - 1)
    with mock.patch.object(pool, "cores", lambda: 1):
        pool.map_threads(fn, 3, pool.MIN_SAMPLES)
    assert set(names) == {threading.current_thread().name}


def test_an_error_in_a_thread_reaches_the_caller() -> None:
    def fn(i: int) -> int:
        if i == 1:
            raise ValueError("marker 1")
        return i

    with mock.patch.object(pool, "cores", lambda: 2), pytest.raises(ValueError, match="marker 1"):
        pool.map_threads(fn, 3, pool.MIN_SAMPLES)


def test_threaded_estimate_is_bit_identical_to_one_thread() -> None:
    # Independent route: the same call with the markers in one thread. Each marker is
    # computed alone in the same order of operations, so the numbers are identical.
    rng = np.random.default_rng(11)
    N = pool.MIN_SAMPLES
    t = np.arange(N) * 1e-3
    Z = np.vstack([np.sin(2 * np.pi * f * t) for f in (0.5, 0.8, 1.1)])
    Z += 1e-3 * rng.standard_normal(Z.shape)
    with mock.patch.object(pool, "cores", lambda: 2):
        two = estimate_kinematics(t, Z, model="white-snap")
    with mock.patch.object(pool, "cores", lambda: 1):
        one = estimate_kinematics(t, Z, model="white-snap")
    np.testing.assert_array_equal(two.acceleration, one.acceleration)
    np.testing.assert_array_equal(two.sd_acceleration, one.sd_acceleration)
    np.testing.assert_array_equal(two.noise_sd, one.noise_sd)
