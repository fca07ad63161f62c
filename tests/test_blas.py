"""Single-threaded BLAS for small solves: the thread count is one inside the block and restored
after it, and the LQR design gives the same gain either way."""

from __future__ import annotations

import numpy as np

from balance_opt import Model, Robot
from balance_opt._util.blas import openblas_libraries, single_threaded
from balance_opt.dynamics.lqr import LQR


def test_inside_the_block_every_openblas_runs_one_thread_and_the_count_is_restored():
    libs = openblas_libraries()
    before = [get() for get, _ in libs]
    with single_threaded():
        assert all(get() == 1 for get, _ in libs)
    assert [get() for get, _ in libs] == before


def test_the_lqr_gain_does_not_depend_on_the_thread_count():
    model = Model(Robot.atlas())
    q = np.array([0.25, 0.30, 0.20])
    K = LQR(model, q).K
    with single_threaded():
        K1 = LQR(model, q).K
    np.testing.assert_allclose(K1, K, rtol=1e-10, atol=1e-9)


def test_overlapping_blocks_in_threads_restore_the_count_only_when_the_last_one_ends():
    import threading

    libs = openblas_libraries()
    before = [get() for get, _ in libs]
    first_in, second_in, first_out = threading.Event(), threading.Event(), threading.Event()

    def first():  # enters first, leaves while the second block is still open
        with single_threaded():
            first_in.set()
            second_in.wait(5)
        first_out.set()

    t = threading.Thread(target=first)
    t.start()
    first_in.wait(5)
    with single_threaded():
        second_in.set()
        first_out.wait(5)
        inside = [get() for get, _ in libs]  # the first block has ended; this one is still open
    t.join(5)
    assert inside == [1] * len(libs)
    assert [get() for get, _ in libs] == before


def test_a_pool_worker_keeps_every_openblas_on_one_thread():
    """The workers of a map's pool (and of a study's) set BLAS to one thread for their whole life."""
    from balance_opt._util.blas import single_threaded_process
    from balance_opt._util.lifeline import tied_pool

    with tied_pool(1, context="spawn", initializer=single_threaded_process) as pool:
        counts = pool.submit(_thread_counts).result(timeout=120)
    assert counts and all(k == 1 for k in counts)


def _thread_counts() -> list[int]:
    return [get() for get, _ in openblas_libraries()]
