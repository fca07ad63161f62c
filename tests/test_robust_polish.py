"""The polish of a robust pose at the reference step (balance_opt.poses.robust, step 3 of its
docstring), on synthetic bounds whose asymmetry the test knows in closed form.

The bounds of a pose are two paraboloids of equal height, p+ = 40 - 30 |q - A|^2 and
-p- = 40 - 30 |q - C|^2 [kg m/s], so the maximin optimum lies on their ridge p+ = -p- (symmetric)
at the search step. At the reference step p+ is raised by a constant ``shift``: every pose that
was symmetric there is now asymmetric by ``shift``. The search and the reference step are told
apart by the settings' dt, as the real BoundsAt (which simulates) is. Whether the returned pose
is symmetric to sym_tol is then checked on the closed-form bounds, not on anything the search
stored."""

from __future__ import annotations

import numpy as np
import pytest

from balance_opt import Model, Robot
from balance_opt.options import Criteria, PoseSearch, Settings
from balance_opt.poses import robust
from balance_opt.poses.manifold import feasible as on_manifold
from balance_opt.poses.manifold import manifold_scan
from balance_opt.poses.problem import pose_problem

ATLAS = Model(Robot.atlas())
PB = pose_problem(ATLAS)
Y = 0.76
A = np.array([0.62, 1.45, 1.25])  # two poses near y_CoM = 0.76 m (as in test_posesearch)
C = np.array([0.75, 1.52, 0.92])
SYM_TOL = 0.05  # [kg m/s] the default of optimise_pose
REFERENCE = Settings(horizon=1.0)  # dt = 1 ms; the search step is coarser (robust.SEARCH_DT)


def closed_form(q, reference: bool, shift: float) -> tuple[float, float]:
    """(p+, p-) [kg m/s] of the synthetic robot at pose q, at the reference step or the search step."""
    q = np.asarray(q, dtype=float)
    p_plus = 40 - 30 * np.sum((q - A) ** 2) + (shift if reference else 0.0)
    return float(p_plus), float(-(40 - 30 * np.sum((q - C) ** 2)))


def synthetic_bounds(shift: float):
    """A BoundsAt whose bisected simulations are replaced by :func:`closed_form` (memoising,
    moving onto the height manifold and ``like`` are the real class's)."""

    class Synthetic(robust.BoundsAt):
        def _bounds(self, q, hint=None, width=None):
            self.evaluations += 1
            at_reference = abs(self.settings.dt - REFERENCE.dt) < 1e-12
            return closed_form(q, at_reference, shift)

    return Synthetic


def run_search(monkeypatch, shift: float, messages: list[str]):
    """robust_pose on the synthetic bounds: (returned pose, its Bounds, local-search ends)."""
    monkeypatch.setattr(robust, "BoundsAt", synthetic_bounds(shift))
    start = manifold_scan(ATLAS, PB, Y, 4, seed=0)[0]

    class EffortPose:  # the least-effort pose is only a start of the search here
        q = start

    search = PoseSearch(starts=6, seed=0, refine=1, opt_tol=1e-3, sym_tol=SYM_TOL, fd_step=5e-3, max_iter=30, scan=0)
    found = robust.robust_pose(ATLAS, PB, Y, "robust", "lqr", search, settings=REFERENCE, criteria=Criteria(),
                               progress=messages.append, effort_pose=EffortPose())
    assert found is not None
    q, bounds, ends, _evaluations, _cert, _status = found
    assert bool(on_manifold(ATLAS, PB, q, Y)[0])
    return q, bounds, ends


def test_a_robust_pose_asymmetric_beyond_sym_tol_only_at_the_reference_step_is_polished_to_sym_tol(monkeypatch):
    """The search step's optimum is symmetric; at the reference step it is off by 1.5 sym_tol
    (between sym_tol and 2 sym_tol): the pose returned must be symmetric to sym_tol there."""
    shift = 1.5 * SYM_TOL
    messages: list[str] = []
    q, bounds, _ = run_search(monkeypatch, shift, messages)
    search_step = closed_form(q, False, shift)
    at_reference = closed_form(q, True, shift)
    assert bounds.p_plus == pytest.approx(at_reference[0], abs=1e-9)  # the returned bounds are the reference step's
    assert bounds.p_minus == pytest.approx(at_reference[1], abs=1e-9)
    asym = abs(at_reference[0] + at_reference[1])
    assert asym <= SYM_TOL, (
        f"the returned pose is asymmetric by {asym:.4f} > sym_tol {SYM_TOL} at the reference step "
        f"(search step: {abs(sum(search_step)):.4f}); polish messages: "
        f"{[m for m in messages if 'polish' in m]}")
    # the premise: without the polish the search step's symmetric optimum would have been off by `shift`
    assert any("polish on the reference bounds" in m for m in messages), messages


def test_a_robust_pose_symmetric_to_sym_tol_at_the_reference_step_is_returned_without_a_polish(monkeypatch):
    """Off by 0.6 sym_tol at the reference step: symmetric enough, returned as confirmed."""
    shift = 0.6 * SYM_TOL
    messages: list[str] = []
    q, bounds, _ = run_search(monkeypatch, shift, messages)
    at_reference = closed_form(q, True, shift)
    assert abs(at_reference[0] + at_reference[1]) <= SYM_TOL
    assert not any("polish" in m for m in messages), messages
    # the maximin of two equal paraboloids: the largest min(p+, -p-) on the manifold, up to the shift
    assert min(at_reference[0], -at_reference[1]) > 30.0


def test_a_better_pose_asymmetric_at_the_reference_step_is_polished_though_a_symmetric_one_outranks_it(
        monkeypatch):
    """Of the poses confirmed at the reference step, a symmetric one (min(p+, -p-) 32.9) outranks one off by
    0.2 > sym_tol (34.1): the polish starts from the second and its symmetric end (34.2) is returned; where
    the asymmetric pose is worse, or better by no more than tol, nothing is polished."""
    sym, off, polished = np.array([0.1, 0.2, 0.3]), np.array([0.4, 0.5, 0.6]), np.array([0.41, 0.5, 0.6])

    class Reference:
        tol = 1e-3
        cache: dict = {}

    starts = []

    def polish(fn, merit, model, pb, y_des, q0, *args, **kwargs):
        starts.append(q0)
        fn.cache[polished.tobytes()] = (polished, (34.2, -34.2))
        return "end"

    monkeypatch.setattr(robust, "trust_region_search", polish)
    # polished where better by more than tol; not where worse, nor where better by less than tol (0.0005)
    for off_bounds, expected in (((34.3, -34.1), polished), ((32.95, -32.75), sym), ((33.1005, -32.9005), sym)):
        ref, ends = Reference(), []
        ref.cache = {sym.tobytes(): (sym, (32.9, -32.9)), off.tobytes(): (off, off_bounds)}
        starts.clear()
        q, b = robust._returned(ATLAS, PB, Y, "robust", SYM_TOL, 5e-3, ref, lambda q: True, ends, None)
        assert np.array_equal(q, expected)
        if expected is polished:
            assert len(starts) == 1 and np.array_equal(starts[0], off) and ends == ["end"] and b == (34.2, -34.2)
        else:
            assert starts == [] and ends == [] and b == (32.9, -32.9)
