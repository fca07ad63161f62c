"""Numeric calls of compiled CasADi functions straight into their C code, through ctypes.

A ``casadi.Function`` called from Python with numpy arrays converts every argument to a ``DM`` and every
result back: 20-70 us a call for functions that evaluate in well under 1 us. :class:`NativeFunction`
calls the same generated C (the library of :func:`balance_opt.dynamics.compiled.compile_library`) with
buffers allocated once, so that a call costs a few microseconds: the numeric wrappers of
:class:`~balance_opt.dynamics.model.Model` use it for single points, where the Python layer, not the
arithmetic, is the cost.

The generated code's calling convention (CasADi's C API)::

    int f(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);
    int f_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);

with ``casadi_real`` a double and ``casadi_int`` a ``long long`` (both checked when a library is opened);
inputs and outputs are the nonzeros of their sparsity, column by column.
"""

from __future__ import annotations

import ctypes
import threading
import time
from pathlib import Path
from typing import Sequence

import casadi as ca
import numpy as np

from balance_opt._util.threads import column_helper
from balance_opt.dynamics.compiled import compile_library

__all__ = ["ColumnFunction", "NativeFunction", "column_functions", "native_functions"]

_INT = ctypes.c_longlong  # casadi_int of the generated code (its default)
_INT_P = ctypes.POINTER(_INT)
SPLIT_WORK_S = 1.5e-4  # [s] a batch estimated to take this long or more is split over two threads (where allowed)


class NativeFunction:
    """One function of a compiled library, called with numpy arrays of its inputs' nonzeros.

    Parameters
    ----------
    library : ctypes.CDLL
        The opened library.
    function : casadi.Function
        The function it was generated from (its name, sparsities and sizes).
    fixed : sequence of array_like, optional
        Values of its last inputs, set once (e.g. a robot's parameters): a call passes only the others.

    Notes
    -----
    Each thread gets its own work buffers, so calls from several threads do not share memory. A call
    returns new arrays (the outputs' nonzeros, dense outputs column-major), never views of the buffers.
    """

    def __init__(self, library: ctypes.CDLL, function: ca.Function, fixed: Sequence = ()):
        name = function.name()
        self.name = name
        self._fn = getattr(library, name)
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        work = getattr(library, f"{name}_work")
        work.restype = ctypes.c_int
        work.argtypes = [_INT_P] * 4
        sizes = [_INT() for _ in range(4)]
        if work(*(ctypes.byref(v) for v in sizes)) != 0:
            raise RuntimeError(f"{name}_work failed")
        self._sizes = tuple(int(v.value) for v in sizes)  # sz_arg, sz_res, sz_iw, sz_w
        self.n_in, self.n_out = function.n_in(), function.n_out()
        self.nnz_in = tuple(function.nnz_in(i) for i in range(self.n_in))
        self.nnz_out = tuple(function.nnz_out(i) for i in range(self.n_out))
        self.shape_out = tuple(function.size_out(i) for i in range(self.n_out))
        self._scatter = []  # per output: None (dense), or the column-major positions of its nonzeros
        for i in range(self.n_out):
            sp = function.sparsity_out(i)
            rows, cols = sp.get_triplet()
            self._scatter.append(None if sp.is_dense() else np.asarray(rows, dtype=np.intp)
                                 + sp.size1() * np.asarray(cols, dtype=np.intp))
        self._all_dense = all(at is None for at in self._scatter)
        self._fixed = [np.asarray(v, dtype=float).ravel() for v in fixed]
        self.n_args = self.n_in - len(self._fixed)  # the inputs a call passes
        self._local = threading.local()

    def _new_buffers(self):
        """This thread's (inputs, outputs, ctypes arguments of the call), made and kept on its first call."""
        sz_arg, sz_res, sz_iw, sz_w = self._sizes
        ins = [np.zeros(k) for k in self.nnz_in]
        for buf, value in zip(ins[self.n_args :], self._fixed):
            buf[:] = value
        outs = [np.zeros(k) for k in self.nnz_out]
        iw = np.zeros(max(sz_iw, 1), dtype=np.int64)
        w = np.zeros(max(sz_w, 1))
        arg = (ctypes.c_void_p * max(sz_arg, 1))(*[a.ctypes.data for a in ins])
        res = (ctypes.c_void_p * max(sz_res, 1))(*[o.ctypes.data for o in outs])
        call = (ctypes.addressof(arg), ctypes.addressof(res), iw.ctypes.data, w.ctypes.data, 0)
        b = self._local.buffers = (ins, outs, call, (arg, res, iw, w))  # the last keeps them alive
        return b

    def _buffers(self):
        """This thread's buffers (:meth:`_new_buffers`)."""
        return getattr(self._local, "buffers", None) or self._new_buffers()

    def __call__(self, *args) -> list[np.ndarray]:
        """The outputs, each dense and flat in column-major order (``shape_out`` gives their shapes), for
        inputs ``args`` (each an array of that input's nonzeros: its values where it is dense).

        Raises
        ------
        ValueError
            An input of the wrong size.
        RuntimeError
            The generated code reported an error.
        """
        b = self._buffers()
        if len(args) != self.n_args:
            raise ValueError(f"{self.name} takes {self.n_args} inputs, got {len(args)}")
        ins, outs, call = b[0], b[1], b[2]
        for buf, a in zip(ins, args):
            if np.size(a) != buf.size:  # (numpy would spread one number over a vector input)
                raise ValueError(f"{self.name}: an input of {np.size(a)} values where {buf.size} are expected")
            buf[:] = a
        if self._fn(*call) != 0:
            raise RuntimeError(f"the compiled {self.name} failed")
        if self._all_dense:
            return [o.copy() for o in outs]
        return [o.copy() if at is None else _dense(o, at, shape) for o, at, shape in zip(outs, self._scatter,
                                                                                     self.shape_out)]


class ColumnFunction:
    """A compiled function of one column applied to every column of a matrix, straight into its C code.

    The function's first input and first (only) output are dense column vectors (a simulation's augmented
    state); its other inputs, dense too, are shared by every column (the parameters). Called with a
    matrix of B columns it runs the generated C once per column, reading and writing the columns in place
    of a copy: a few microseconds a call where a ``casadi.Function`` called from Python spends 50-100 us
    converting its arguments and results (a simulation's search calls it thousands of times). A batch
    estimated (from the last calls) to take :data:`SPLIT_WORK_S` or more runs its second half on a helper
    thread where this process may use two cores (:mod:`balance_opt._util.threads`); the columns are the
    same either way.

    Parameters
    ----------
    library : ctypes.CDLL
        The opened library.
    function : casadi.Function
        The function it was generated from.

    Raises
    ------
    ValueError
        A function of another form (a sparse input or output, a first input that is not a column, or
        more than one output).
    """

    def __init__(self, library: ctypes.CDLL, function: ca.Function):
        _check_column_form(function)
        self.name = function.name()
        self._native = NativeFunction(library, function)  # its symbol, work sizes and per-thread buffers
        self.size_in, self.size_out = function.size1_in(0), function.size1_out(0)
        self._seconds_per_column = 0.0  # a running estimate: a batch goes on two threads where it pays

    def __call__(self, x: np.ndarray, *shared) -> np.ndarray:
        """The output for each column of ``x``, shape (size_out, B), ``x`` of shape (size_in, B) (or
        (size_in,)), the other inputs as arrays of their values (column-major), shared by every column.

        Raises
        ------
        ValueError
            An input of the wrong size.
        RuntimeError
            The generated code reported an error.
        """
        native = self._native
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            x = x[:, None]
        if x.shape[0] != self.size_in or len(shared) != native.n_in - 1:
            raise ValueError(f"{self.name} takes columns of {self.size_in} values and {native.n_in - 1} shared "
                             f"inputs, got shape {x.shape} and {len(shared)}")
        x = np.asfortranarray(x)  # each column contiguous
        values = []
        for k, a in enumerate(shared, start=1):
            a = np.asarray(a, dtype=float).ravel(order="F")
            if a.size != native.nnz_in[k]:
                raise ValueError(f"{self.name}: a shared input of {a.size} values where {native.nnz_in[k]} are "
                                 "expected")
            values.append(a)
        out = np.empty((self.size_out, x.shape[1]), order="F")
        B = x.shape[1]
        helper = column_helper() if B >= 2 and self._seconds_per_column * B >= SPLIT_WORK_S else None
        half = (B + 1) // 2
        start = time.perf_counter()
        other = None
        if helper is not None:  # the second half on the helper thread, the first here (each call releases the GIL)
            try:
                other = helper.submit(self._columns, x, out, values, half, B)
            except RuntimeError:  # the interpreter is shutting down: no new work for threads
                other = None
        if other is None:
            self._columns(x, out, values, 0, B)
        else:
            try:
                self._columns(x, out, values, 0, half)
            finally:
                other.result()  # (an interrupt here leaves the helper to finish its columns into `out`)
        per_column = (time.perf_counter() - start) * (1 if other is None else 2) / B
        self._seconds_per_column = 0.5 * (self._seconds_per_column + per_column)
        return out

    def _columns(self, x: np.ndarray, out: np.ndarray, shared: list[np.ndarray], first: int, stop: int) -> None:
        """Columns ``first .. stop - 1`` of ``x`` through the C code into ``out``, with this thread's buffers."""
        native = self._native
        ins, outs, call, (arg, res, _, _) = native._buffers()
        for buf, a in zip(ins[1:], shared):
            buf[:] = a
        fn, x0, y0 = native._fn, x.ctypes.data, out.ctypes.data
        step_in, step_out = 8 * self.size_in, 8 * self.size_out
        try:
            for j in range(first, stop):
                arg[0], res[0] = x0 + j * step_in, y0 + j * step_out
                if fn(*call) != 0:
                    raise RuntimeError(f"the compiled {self.name} failed")
        finally:  # the buffers' own addresses back, for this thread's next call
            arg[0], res[0] = ins[0].ctypes.data, outs[0].ctypes.data


class CasadiColumns:
    """The same call as :class:`ColumnFunction` through a ``casadi.Function`` (where nothing is compiled
    natively): CasADi evaluates a matrix of columns column by column itself."""

    def __init__(self, function: ca.Function):
        self.name = function.name()
        self.function = function

    def __call__(self, x: np.ndarray, *shared) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.asarray(self.function(x[:, None] if x.ndim == 1 else x, *shared))


def _check_column_form(function: ca.Function) -> None:
    dense = all(function.sparsity_in(i).is_dense() for i in range(function.n_in()))
    if function.n_out() != 1 or function.size2_in(0) != 1 or function.size2_out(0) != 1 or not dense \
            or not function.sparsity_out(0).is_dense():
        raise ValueError(f"{function.name()} is not a dense function of one column and shared inputs")


def column_functions(name: str, functions: Sequence[ca.Function]) -> dict[str, ColumnFunction | CasadiColumns]:
    """Column-by-column calls of ``functions`` (see :class:`ColumnFunction`), compiled into one cached library.

    Parameters
    ----------
    name : str
        The library's name.
    functions : sequence of casadi.Function
        Functions of one column and shared inputs.

    Returns
    -------
    dict of str to ColumnFunction or CasadiColumns
        By function name: native calls where the library opens with double and long long number types,
        else calls of the loaded library through CasADi (or, with no compiler, of the CasADi functions).

    Raises
    ------
    ValueError
        A function not of that form.
    """
    for f in functions:
        _check_column_form(f)

    def load(library: Path) -> dict[str, ColumnFunction | CasadiColumns]:
        lib = _opened(library)
        if lib is None:  # other number types: CasADi's own call of the same library
            return {f.name(): CasadiColumns(ca.external(f.name(), str(library))) for f in functions}
        return {f.name(): ColumnFunction(lib, f) for f in functions}

    loaded = compile_library(name, functions, load)  # one build (or one failed attempt), not a second for CasADi
    return loaded if loaded is not None else {f.name(): CasadiColumns(f) for f in functions}


def _dense(nonzeros: np.ndarray, at: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    out = np.zeros(shape[0] * shape[1])
    out[at] = nonzeros
    return out


def _opened(library: Path) -> ctypes.CDLL | None:
    """The library opened by ctypes, or None where its number types are not double and long long."""
    lib = ctypes.CDLL(str(library))
    prefix = library.name.rsplit("_", 1)[0]  # the generated file's name: the library's name before its key
    try:
        int_size, real_size = getattr(lib, f"{prefix}_casadi_int_size"), getattr(lib, f"{prefix}_casadi_real_size")
    except AttributeError:
        return None
    int_size.restype = real_size.restype = ctypes.c_int
    if int_size() != ctypes.sizeof(_INT) or real_size() != ctypes.sizeof(ctypes.c_double):
        return None
    return lib


def native_functions(name: str, functions: Sequence[ca.Function], fixed: Sequence = ()) -> dict[str, NativeFunction]:
    """Native calls of ``functions``, compiled into one cached library.

    Parameters
    ----------
    name : str
        The library's name (its cache file is ``<name>_<hash>.so``).
    functions : sequence of casadi.Function
        The functions (each exported under its own name).
    fixed : sequence of array_like, optional
        Values of every function's last inputs, set once (e.g. a robot's parameters [SI units]).

    Returns
    -------
    dict of str to NativeFunction
        By function name; empty where nothing can be compiled (no compiler) or the library's number types
        are not double and long long (the callers then use the CasADi functions themselves).
    """
    lib = compile_library(name, functions, _opened)
    if lib is None:
        return {}
    return {f.name(): NativeFunction(lib, f, fixed) for f in functions}
