"""The native calls of the model's compiled functions (:mod:`balance_opt.dynamics.native`) are the CasADi
functions: every numeric wrapper of :class:`~balance_opt.Model` at a single point (the native path) equals
the same wrapper on a large batch (CasADi's own call), as do small batches (point by point) and the CasADi
virtual machine, on random robots of 1-5 links; a column function runs each column as CasADi does; its forward dynamics equal the Newton-Euler recursion of ``tests/``; a sparse output is
scattered where it belongs; threads do not share buffers; and without a compiler
the wrappers take CasADi's path with the same numbers."""

from __future__ import annotations

import threading

import casadi as ca
import newton_euler as ne
import numpy as np
import pytest

from balance_opt import Model, Robot
from balance_opt.dynamics.model import NATIVE_BATCH
from balance_opt.dynamics.native import native_functions


def _calls(model: Model, q, dq, tau, xi, p):
    return {
        "M": lambda b: model.M(b(q)), "H": lambda b: model.H(b(q), b(dq)), "Phi": lambda b: model.Phi(b(q)),
        "ddq": lambda b: model.ddq(b(q), b(dq), b(tau)), "com": lambda b: model.com(b(q)),
        "joints": lambda b: model.joint_positions(b(q)), "J_com": lambda b: model.com_jacobian(b(q)),
        "grf": lambda b: model.grf(b(q), b(dq), b(tau)), "cop": lambda b: model.cop(b(q), b(dq), b(tau)),
        "atr": lambda b: model.atr(b(q), b(dq), b(tau), b(xi)), "utr": lambda b: model.utr(b(q), b(dq), b(tau), b(xi)),
        "push": lambda b: model.push(b(q), b(p)), "energy": lambda b: model.energy(b(q), b(dq)),
    }


@pytest.mark.parametrize("n", [1, 2, 3, pytest.param(5, marks=pytest.mark.slow)])
def test_a_point_by_the_native_path_is_a_batch_of_one_by_casadi(n):
    rng = np.random.default_rng(40 + n)
    model = Model(ne.random_robot(rng, n))
    assert model._native, "a compiler is present: the native path is what this test checks"
    chain = ne.Chain.from_robot(model.robot)
    for _ in range(10):
        q, dq, tau = rng.uniform(-1, 1, n), rng.uniform(-3, 3, n), rng.uniform(-200, 200, n)
        xi, p = float(rng.uniform(-0.1, 0.2)), float(rng.uniform(-40, 40))
        for name, call in _calls(model, q, dq, tau, xi, p).items():
            point = np.asarray(call(lambda v: v))
            # a batch larger than NATIVE_BATCH is CasADi's own call; a batch of one or two takes the native
            # path point by point, as a point does
            big = NATIVE_BATCH + 1
            batch = np.asarray(call(lambda v: np.tile(np.asarray(v, float).reshape(1, -1), (big, 1)) if np.ndim(v)
                                    else np.full(big, v)))
            one = np.asarray(call(lambda v: np.asarray(v, float).reshape(1, -1) if np.ndim(v) else np.array([v])))
            two = np.asarray(call(lambda v: np.tile(np.asarray(v, float).reshape(1, -1), (2, 1)) if np.ndim(v)
                                  else np.array([v, v])))
            assert point.shape == batch.shape[1:] == one.shape[1:] == two.shape[1:] and len(one) == 1, name
            assert len(batch) == big and len(two) == 2, name
            np.testing.assert_allclose(point, batch[0], rtol=1e-12, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(one[0], batch[1], rtol=1e-12, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(two, batch[:2], rtol=1e-12, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(model.ddq(q, dq, tau), ne.forward_dynamics(chain, q, dq, tau), rtol=1e-9,
                                   atol=1e-9)
        np.testing.assert_allclose(model.com(q), ne.com(chain, q), rtol=1e-12, atol=1e-12)


def test_a_small_batch_of_distinct_points_is_each_point():
    """A batch of up to NATIVE_BATCH points (the native path, point by point) and a larger one (CasADi's) give
    each row's own point, in order."""
    rng = np.random.default_rng(7)
    model = Model(ne.random_robot(rng, 3))
    assert model._native, "a compiler is present: the native path is what this test checks"
    for size in (2, NATIVE_BATCH, NATIVE_BATCH + 3):
        q, dq, tau = rng.uniform(-1, 1, (size, 3)), rng.uniform(-3, 3, (size, 3)), rng.uniform(-200, 200, (size, 3))
        xi, p = rng.uniform(-0.1, 0.2, size), rng.uniform(-40, 40, size)
        for name, call in _calls(model, q, dq, tau, xi, p).items():
            rows = np.asarray(call(lambda v: v))
            for j in range(size):
                point = np.asarray(_calls(model, q[j], dq[j], tau[j], float(xi[j]), float(p[j]))[name](lambda v: v))
                np.testing.assert_allclose(rows[j], point, rtol=1e-12, atol=1e-12, err_msg=f"{name} row {j}")


def test_the_native_path_is_the_casadi_virtual_machine():
    model = Model(Robot.atlas())
    assert model._native, "a compiler is present: the native path is what this test checks"
    rng = np.random.default_rng(2)
    for _ in range(50):
        q, dq, tau = rng.uniform(-1, 1, 3), rng.uniform(-3, 3, 3), rng.uniform(-300, 300, 3)
        vm = model.functions["ddq"](q, dq, tau, model.P)  # an SX Function, run by CasADi's interpreter
        np.testing.assert_allclose(model.ddq(q, dq, tau), np.asarray(vm).ravel(), rtol=1e-12, atol=1e-12)
        vm = model.functions["cop"](q, dq, tau, model.P)
        assert model.cop(q, dq, tau) == pytest.approx(float(vm), rel=1e-12, abs=1e-12)


def test_a_sparse_output_is_scattered_to_its_place(tmp_path, monkeypatch):
    monkeypatch.setenv("BALANCE_OPT_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 2)
    out = ca.SX(3, 2)
    out[2, 0], out[0, 1] = x[0] * x[1], ca.sin(x[1])  # four structural zeros
    f = ca.Function("sparse_test", [x], [out, ca.sum1(x)])
    native = native_functions("native_sparse_test", [f])["sparse_test"]
    got, total = native(np.array([2.0, 0.5]))
    expected = np.array(f(np.array([2.0, 0.5]))[0])
    np.testing.assert_allclose(got.reshape(native.shape_out[0], order="F"), expected, rtol=1e-14, atol=0)
    assert total.shape == (1,) and total[0] == pytest.approx(2.5, rel=1e-15)
    empty = native_functions("native_empty_test", [ca.Function("empty_test", [x], [ca.SX(3, 1)])])["empty_test"]
    np.testing.assert_array_equal(empty(np.array([2.0, 0.5]))[0], np.zeros(3))  # no nonzeros: all zero
    with pytest.raises(ValueError, match="an input of 1 values where 2 are expected"):
        native(np.array([1.0]))  # not spread over the vector
    with pytest.raises(ValueError, match="takes 1 inputs, got 2"):
        native(np.zeros(2), np.zeros(2))


def test_threads_do_not_share_buffers():
    model = Model(Robot.atlas())
    assert model._native  # every thread takes the native path
    rng = np.random.default_rng(9)
    states = [rng.uniform(-1, 1, 3) for _ in range(8)]
    expected = [model.com(q) for q in states]
    errors = []

    def work(k):
        for _ in range(2000):
            q = states[k]
            if not np.allclose(model.com(q), expected[k], rtol=1e-14, atol=1e-15):
                errors.append(k)
                return

    threads = [threading.Thread(target=work, args=(k,)) for k in range(len(states))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors


def test_without_a_compiler_the_wrappers_take_casadis_path(monkeypatch):
    monkeypatch.setenv("BALANCE_OPT_COMPILE", "0")
    model = Model(Robot.atlas())
    q, dq = np.array([0.3546, 1.2473, 1.6096]), np.array([0.4, -0.2, 0.1])
    tau = model.Phi(q)
    assert model._native == {}
    monkeypatch.delenv("BALANCE_OPT_COMPILE")
    native = Model(Robot.atlas())
    assert native._native
    for name in ("M", "cop", "grf", "com", "energy"):
        a = {"M": lambda m: m.M(q), "cop": lambda m: m.cop(q, dq, tau), "grf": lambda m: m.grf(q, dq, tau),
             "com": lambda m: m.com(q), "energy": lambda m: m.energy(q, dq)}[name]
        np.testing.assert_allclose(a(model), a(native), rtol=1e-12, atol=1e-12, err_msg=name)


def test_a_column_function_runs_each_column_as_casadi_does(tmp_path, monkeypatch):
    """The column-by-column native call of a simulation-like function (a column in, shared parameters)
    gives CasADi's own results for every column, any number of columns, one column as a vector; a wrong
    size is refused, and so is a function of another form."""
    from balance_opt.dynamics.native import CasadiColumns, ColumnFunction, column_functions

    monkeypatch.setenv("BALANCE_OPT_CACHE", str(tmp_path))
    x, theta, noise = ca.SX.sym("x", 4), ca.SX.sym("theta", 3), ca.SX.sym("noise", 2, 3)
    y = ca.vertcat(ca.sin(x[0]) * theta[0] + x[3], x[1] * theta[1] - ca.sum2(noise)[0], x[2] ** 2 + theta[2],
                   ca.exp(x[3]) * noise[1, 2], x[0] * x[1])
    f = ca.Function("column_test", [x, theta, noise], [y])
    fns = column_functions("native_column_test", [f])
    assert isinstance(fns["column_test"], ColumnFunction)
    rng = np.random.default_rng(3)
    th, nz = rng.normal(size=3), rng.normal(size=(2, 3))
    for cols in (1, 2, 7):
        X = rng.normal(size=(4, cols))
        got = fns["column_test"](X, th, nz)
        assert got.shape == (5, cols)
        np.testing.assert_allclose(got, np.asarray(f(X, th, nz)), rtol=1e-15, atol=0)
        np.testing.assert_allclose(got, CasadiColumns(f)(X, th, nz), rtol=1e-15, atol=0)
    np.testing.assert_allclose(fns["column_test"](X[:, 0], th, nz)[:, 0], got[:, 0], rtol=1e-15, atol=0)
    with pytest.raises(ValueError, match="columns of 4 values"):
        fns["column_test"](rng.normal(size=(3, 2)), th, nz)
    with pytest.raises(ValueError, match="a shared input of 2 values where 3 are expected"):
        fns["column_test"](X, th[:2], nz)
    with pytest.raises(ValueError, match="not a dense function of one column"):
        column_functions("native_pair_test", [ca.Function("pair_test", [x], [x[:2], x[2:]])])  # two outputs


def test_a_batch_split_over_two_threads_is_the_batch_on_one(monkeypatch):
    """A batch of simulations run with the helper thread (its work estimate forced above the split) gives
    exactly the columns of the same batch on one thread, for the fixed-step and the continuous integrator,
    batches of 2, 3 and 9 pushes; and the helper thread was used."""
    import balance_opt.dynamics.native as native
    from balance_opt._util import threads
    from balance_opt.sim.simulator import Simulator

    model = Model(Robot.atlas())
    q = np.array([0.3546, 1.2473, 1.6096])
    used = []
    real = threads.column_helper

    def counted():
        helper = real()
        used.append(helper is not None)
        return helper

    monkeypatch.setattr(native, "column_helper", counted)
    monkeypatch.setattr(native, "SPLIT_WORK_S", 0.0)  # split every batch of two or more
    before = threads.column_threads()
    try:
        for integrator in ("fixed", "continuous"):
            sim = Simulator(model, q, "atr", integrator=integrator)
            for pushes in ([5.0, -30.0], [20.0, 45.0, -12.0], np.linspace(-25.0, 50.0, 9)):
                threads.set_column_threads(1)
                one = sim.run(pushes)
                threads.set_column_threads(2)
                two = sim.run(pushes)
                np.testing.assert_array_equal(one, two)
    finally:
        threads.set_column_threads(before)
    assert any(used)


def test_pool_workers_and_a_setting_of_one_use_one_thread(monkeypatch):
    """A pool worker runs its simulations on one thread (the pool's processes use the cores); so does a
    process told BALANCE_OPT_THREADS=1; an unreadable value is taken as 1."""
    from balance_opt._util import threads
    from balance_opt._util.executors import LocalPool

    pool = LocalPool(1)
    try:
        assert pool.submit(threads.column_threads).result(timeout=120) == 1
    finally:
        pool.close()
    for value, want in (("1", 1), ("2", 2), ("many", 1)):
        monkeypatch.setenv(threads.THREADS_ENV, value)
        assert threads.default_column_threads() == want


_FORKED: dict = {}  # what a forked child finds in its copy of this module


def _run_forked(pushes):
    return _FORKED["sim"].run(pushes)


def test_a_forked_child_makes_its_own_helper_thread(monkeypatch):
    """A child forked after the helper thread started (its copy of the executor has no thread) runs a split
    batch to the end with the same columns as its parent."""
    import multiprocessing

    import balance_opt.dynamics.native as native
    from balance_opt._util import threads
    from balance_opt.sim.simulator import Simulator

    model = Model(Robot.atlas())
    sim = Simulator(model, np.array([0.3546, 1.2473, 1.6096]), "lqr", integrator="continuous")
    pushes = np.array([5.0, 20.0, -8.0])
    monkeypatch.setattr(native, "SPLIT_WORK_S", 0.0)  # split every batch of two or more
    before = threads.column_threads()
    threads.set_column_threads(2)
    try:
        want = sim.run(pushes)
        assert threads.column_helper() is not None
        _FORKED["sim"] = sim
        ctx = multiprocessing.get_context("fork")
        with ctx.Pool(1) as pool:
            got = pool.apply_async(_run_forked, (pushes,)).get(timeout=120)
    finally:
        threads.set_column_threads(before)
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("n", [1, 3, 4])
def test_linearised_is_the_newton_euler_dynamics_differenced_by_either_path(n):
    """Model.linearised at random points (moving, any torque) by the native call and by CasADi's: the central
    differences of the Newton-Euler forward dynamics of tests/ (an independent route), A's upper half [0 I]
    and B's upper half 0 exactly; a batch or a wrong length is refused."""
    rng = np.random.default_rng(70 + n)
    model = Model(ne.random_robot(rng, n))
    assert model._native, "a compiler is present: the native path is what this test checks"
    chain = ne.Chain.from_robot(model.robot)
    h = 1e-6
    for _ in range(5):
        q, dq, tau = rng.uniform(-0.8, 0.8, n), rng.uniform(-2, 2, n), rng.uniform(-100, 100, n)
        A, B = model.linearised(q, dq, tau)
        A_vm, B_vm = (np.asarray(v) for v in model.functions["linearised"](q, dq, tau, model.P))
        np.testing.assert_allclose(A, A_vm, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(B, B_vm, rtol=1e-12, atol=1e-12)
        assert np.array_equal(A[:n], np.c_[np.zeros((n, n)), np.eye(n)]) and np.array_equal(B[:n], np.zeros((n, n)))
        x = np.r_[q, dq]
        for j in range(2 * n):
            e = np.zeros(2 * n)
            e[j] = h
            up, down = (ne.forward_dynamics(chain, *np.split(x + s * e, 2), tau) for s in (1, -1))
            np.testing.assert_allclose(A[n:, j], (up - down) / (2 * h), rtol=1e-5, atol=1e-4 * np.abs(A).max())
        for j in range(n):
            e = np.zeros(n)
            e[j] = h * 100
            up, down = (ne.forward_dynamics(chain, q, dq, tau + s * e) for s in (1, -1))
            np.testing.assert_allclose(B[n:, j], (up - down) / (2 * h * 100), rtol=1e-6, atol=1e-9)
    with pytest.raises(ValueError, match="one point"):
        model.linearised(np.zeros((2, n)), np.zeros(n), np.zeros(n))
    with pytest.raises(ValueError, match="entries"):
        model.linearised(np.zeros(n + 1), np.zeros(n), np.zeros(n))
