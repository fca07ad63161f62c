"""The paper's claims checked against a study's result tables, and ``comparison.md`` that lists them.

:func:`headline_numbers` reads the tables of one study (lists of row dicts, as
:func:`balance_opt.study.read_study` returns them) and its manifest, and returns the numbers the
claims are judged on (``numbers.json``): gain ranges, the bounds and poses by height, a summary of
every sampled trajectory and the peak ankle torques. :data:`CLAIMS` are the paper's statements, one
named check each; :func:`check_claims` judges them on the numbers of several studies (``holds``,
``does not hold`` with the measured cause, or ``not comparable`` where the tables lack what would
decide it), and :func:`write_comparison` writes them, with a count line, as ``comparison.md``.

Units: gains are relative magnitudes abs(p) / abs(p_LQR) - 1 (p+ and p- in kg m/s at the same pose and
target CoM height); CoM x in m from the ankle (+x towards the toes); angles in rad; torques in N m;
steady-state effort Phi^T Phi in N^2 m^2.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from balance_opt._util.atomic import atomic_write
from balance_opt.report.columns import POSES
from balance_opt.report.rows import adapting as _adapting
from balance_opt.report.rows import bounds as _bounds
from balance_opt.report.rows import labels as _labels
from balance_opt.report.rows import ok as _ok
from balance_opt.report.rows import pose_name, sorted_rows, strategy_order
from balance_opt.report.rows import poses as _poses
from balance_opt.report.rows import strategies as _strategies
from balance_opt.report.rows import trajectories as _trajectories

__all__ = ["headline_numbers", "Claim", "Verdict", "Studies", "CLAIMS", "VERDICTS", "TOLERANCES", "check_claims",
           "comparison_rows", "count_line", "write_comparison"]

VERDICTS = ("holds", "does not hold", "not comparable")
PAPER_STRATEGIES = ("lqr", "atr", "utr")
PAPER_POSES = ("effort", "robust-lqr", "robust-atr", "robust-utr")

# What "the same", "close to" and "about" mean when a claim is judged (stated in comparison.md).
GAIN_TOL = 0.05  # an end of a gain range the paper states: within 5 percentage points
SAME_X = 0.002  # [m] CoM x "the same within resolution"
SAME_Q = 0.01  # [rad] joint angles "the same" (the success test's q_tol)
EDGE_TOL = 1e-3  # [m] the CoP "at the edge" of the RoT
OVERSHOOT = 0.10  # a joint passing its setpoint by more than this fraction of its largest excursion
MIN_EXCURSION = 0.01  # [rad] joints that move less are not judged for overshoot
SETTLED_TAU, SETTLED_X = 1.0, 1e-3  # [N m], [m] converged to the steady state at the end of a run
TORQUE_CLOSE = 0.25  # "close to 200 N m": within 25 %
SWITCH_ABOUT = (0.0, 0.1)  # [s] "about 0.05 s earlier": earlier by more than 0 and at most 0.1 s
SIGNIFICANT = 0.5  # recovery effort "significantly smaller": at most half
TREND = -0.8  # a trend over height: Spearman rank correlation with y_CoM at most this
CHATTER = 2  # chattering: more returns to the RoT edge after a switch back than this, in one run
UPRIGHT_END = 0.895  # [m] the paper's exception interval "between approximately 0.96 and 0.90"
NOT_SETTLED = "not_recovered"  # the reason of a run still moving at the horizon (the success test decides)

TOLERANCES = (
    f"a gain range's ends within {100 * GAIN_TOL:.0f} percentage points of the paper's; \"more robust\" by more "
    f"than the bound's bisection tolerance; the same CoM x within {1000 * SAME_X:.0f} mm, the same joint angles "
    f"within {SAME_Q} rad; the CoP at the RoT edge within {1000 * EDGE_TOL:.0f} mm; an overshoot is a joint "
    f"passing its setpoint, after its largest excursion, by more than {100 * OVERSHOOT:.0f} % of that excursion "
    f"(joints that move less than {MIN_EXCURSION} rad are not judged; the largest, not the first, excursion "
    f"because the hip's first motion after a push is a small counter-motion of the impulse's velocity "
    f"distribution); converged at the end of a run within {SETTLED_TAU:g} N m and {1000 * SETTLED_X:.0f} mm; "
    f"\"close to\" within {100 * TORQUE_CLOSE:.0f} %; \"about 0.05 s earlier\" earlier by more than "
    f"{SWITCH_ABOUT[0]:g} and at most {SWITCH_ABOUT[1]:g} s; \"significantly smaller\" at most "
    f"{SIGNIFICANT:g} times; a trend over height a Spearman rank correlation with y_CoM of at most {TREND:g}; "
    f"chattering more than {CHATTER} returns to the RoT edge after a switch back in one run")


# ----------------------------------------------------------------- headline numbers (from the tables)

def _gain(a: float, b: float) -> float | None:
    """Relative gain abs(a) / abs(b) - 1, or None when b is 0."""
    return abs(a) / abs(b) - 1.0 if b else None


def _range(values: list) -> dict | None:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return {"min": min(vals), "max": max(vals), "count": len(vals)} if vals else None


def _by_height(rows: list[dict]) -> dict[float, dict]:
    return {r["y_target"]: r for r in rows}


def _gains_over_lqr(tables: dict) -> dict:
    """Per pose criterion and adapting strategy: the gains of p+ and p- over LQR at the same poses."""
    gains = {}
    for label in _labels(tables):
        lqr = _by_height(_bounds(tables, label, "lqr"))
        if not lqr:
            continue
        per = {}
        for s in _adapting(tables):
            rows = _bounds(tables, label, s)
            vals: dict[str, list[float | None]] = {"plus": [], "minus": []}
            for r in rows:
                b = lqr.get(r["y_target"])
                if b is not None:
                    vals["plus"].append(_gain(r["p_plus"], b["p_plus"]))
                    vals["minus"].append(_gain(r["p_minus"], b["p_minus"]))
            if rows:
                per[s] = {"plus": _range(vals["plus"]), "minus": _range(vals["minus"]),
                          "all": _range(vals["plus"] + vals["minus"]),
                          "heights": [r["y_target"] for r in rows]}
        if per:
            gains[label] = per
    return {"gains_over_lqr": gains} if gains else {}


def _own_pose_gains(tables: dict) -> dict:
    """Each strategy at its own robust poses against LQR at its own (Fig. 4c), and the asymmetry abs(p+ + p-)."""
    own_lqr = _by_height(_bounds(tables, "robust-lqr", "lqr"))
    if not own_lqr:
        return {}
    own = {}
    for s in _adapting(tables):
        rows = _bounds(tables, f"robust-{s}", s)
        vals: dict[str, list[float | None]] = {"smaller": [], "plus": [], "minus": []}
        for r in rows:
            b = own_lqr.get(r["y_target"])
            if b is not None:
                vals["smaller"].append(_gain(r["smaller"], b["smaller"]))
                vals["plus"].append(_gain(r["p_plus"], b["p_plus"]))
                vals["minus"].append(_gain(r["p_minus"], b["p_minus"]))
        if rows:
            own[s] = {k: _range(v) for k, v in vals.items()}
    asym = {s: _range([abs(r["p_plus"] + r["p_minus"]) for r in _bounds(tables, f"robust-{s}", s)])
            for s in _strategies(tables, False)}
    return {"own_pose_gains": own, "own_pose_asymmetry": asym}


def _locked_gains(tables: dict) -> dict:
    """Joint-locked strategies against unlocked LQR at the same poses (Fig. 7a)."""
    locked = {}
    for label in _labels(tables):
        unl = _by_height(_bounds(tables, label, "lqr"))
        for s in _strategies(tables, True):
            rows = _bounds(tables, label, s, True)
            vals = [g for r in rows if (b := unl.get(r["y_target"])) is not None
                    for g in (_gain(r["p_plus"], b["p_plus"]), _gain(r["p_minus"], b["p_minus"]))]
            if rows and vals:
                locked[f"{s}_locked_vs_lqr_unlocked@{label}"] = _range(vals)
    return {"locked_gains": locked} if locked else {}


def _recovery_effort(tables: dict) -> dict:
    """Recovery effort of the locked strategies over unlocked LQR's, pushed from a bound (Fig. 7b)."""
    rec = [r for r in _ok(tables["outcomes"]) if r.get("push_from")]
    if not rec:
        return {}
    ref = {r["y_target"]: r for r in rec if r["strategy"] == "lqr" and not r["locked"]}
    ratios = {}
    for s in strategy_order({r["strategy"] for r in rec if r["locked"]}):
        rows = [r for r in rec if r["strategy"] == s and r["locked"]]
        vals = [r["effort"] / ref[r["y_target"]]["effort"] for r in rows if r["y_target"] in ref]
        vals_rel = [r["effort_rel"] / ref[r["y_target"]]["effort_rel"] for r in rows
                    if r["y_target"] in ref and ref[r["y_target"]]["effort_rel"]]
        if vals:
            ratios[f"{s}_locked"] = {"effort_ratio": _range(vals), "effort_rel_ratio": _range(vals_rel),
                                     "all_survived": all(r["survived"] for r in rows)}
    return {"recovery_effort_vs_lqr_unlocked": ratios | {
        "lqr_unlocked_all_survived": all(r["survived"] for r in ref.values())}}


def _pushes(tables: dict) -> dict:
    """The outcomes of the fixed pushes (Fig. 5) and the bounds at their poses."""
    fixed = [r for r in _ok(tables["outcomes"]) if not r.get("push_from")]
    if not fixed:
        return {}
    at = {(f["pose"], f["y_target"]) for f in fixed}
    return {"pushes": [{k: r.get(k) for k in ("pose", "y_target", "strategy", "locked", "push", "survived", "reason",
                                              "t_fail", "last_switch_s", "peak_cop")} for r in fixed],
            "bounds_at_pushes": [{k: r.get(k) for k in ("pose", "y_target", "strategy", "locked", "p_plus", "p_minus")}
                                 for r in _ok(tables["bounds"]) if (r["pose"], r["y_target"]) in at]}


def _com_x(tables: dict) -> dict:
    """The CoM x [m] of the poses per criterion, and ATR-robust minus LQR-robust (Fig. 4a)."""
    out: dict[str, dict | None] = {}
    com = {label: _range([r["x_com"] for r in _poses(tables, label)]) for label in _labels(tables)}
    if com:
        out["com_x"] = com
    atr, lqr = _by_height(_poses(tables, "robust-atr")), _by_height(_poses(tables, "robust-lqr"))
    if atr and lqr:
        out["com_x_robust_atr_minus_lqr"] = _range([atr[y]["x_com"] - lqr[y]["x_com"] for y in atr if y in lqr])
    return out


def _atr_vs_utr(tables: dict) -> dict:
    """The heights at which ATR is more robust to negative pushes, UTR to positive ones."""
    cmp_ = {}
    for label in _labels(tables):
        atr, utr = _by_height(_bounds(tables, label, "atr")), _by_height(_bounds(tables, label, "utr"))
        ys = sorted(set(atr) & set(utr))
        if ys:
            cmp_[label] = {"atr_more_robust_negative": [y for y in ys if atr[y]["p_minus"] < utr[y]["p_minus"]],
                           "utr_more_robust_positive": [y for y in ys if utr[y]["p_plus"] > atr[y]["p_plus"]],
                           "heights": ys}
    return {"atr_vs_utr": cmp_} if cmp_ else {}


def _bound_rows(tables: dict) -> dict:
    """Per pose criterion and strategy (``atr@locked`` for the joint-locked model): the bounds by height,
    with the pose's CoM x and effort and what ended the first failing push beyond each side."""
    out: dict[str, dict[str, list[dict]]] = {}
    for r in sorted_rows(_ok(tables["bounds"])):
        key = r["strategy"] + ("@locked" if r["locked"] else "")
        out.setdefault(r["pose"], {}).setdefault(key, []).append({
            "y": r["y_target"], "x_com": r.get("x_com"), "effort": r.get("effort"), "p_plus": r["p_plus"],
            "p_minus": r["p_minus"], "tol": r.get("tol") or 0.0, "limit_plus": r.get("limit_plus_reason"),
            "limit_minus": r.get("limit_minus_reason")})
    return {"bound_rows": out} if out else {}


def _pose_rows(tables: dict) -> dict:
    """Per pose criterion: the poses by height (joint angles, CoM x, effort, steady-state torques)."""
    out = {}
    for label in _labels(tables):
        rows = []
        for r in _poses(tables, label):
            n = POSES.links("q{}", r)
            rows.append({"y": r["y_target"], "x_com": r["x_com"], "effort": r.get("effort"),
                         "q": [r[c] for c in POSES.names("q{}", n)],
                         "tau_ss": [r.get(c) for c in POSES.names("tau_ss{}", n)]})
        if rows:
            out[label] = rows
    return {"pose_rows": out} if out else {}


def _excursions(q: np.ndarray) -> dict:
    """Per joint: the largest excursion from the setpoint (q at t = 0: a push changes velocities only)
    and how far the joint then passes the setpoint on the other side (0 when it does not) [rad]."""
    excursion: list[float | None] = []
    overshoot: list[float | None] = []
    q = np.asarray(q, dtype=float)  # a missing angle (None) becomes nan
    for j in range(q.shape[1]):
        e = q[:, j] - q[0, j]
        if not np.all(np.isfinite(e)):
            excursion.append(None)
            overshoot.append(None)
            continue
        i = int(np.argmax(np.abs(e)))
        sign = 1.0 if e[i] >= 0 else -1.0
        excursion.append(float(e[i]))
        overshoot.append(float(max(0.0, -np.min(sign * e[i:]))))
    return {"excursion": excursion, "overshoot": overshoot}


def _edge_error(cop: np.ndarray, mode: np.ndarray, rot: list | None) -> float | None:
    """The largest distance [m] of the CoP from the RoT edge the strategy holds it on (mode +1 toe, -1 heel)."""
    adapting = mode != 0
    if rot is None or not adapting.any():
        return None
    edge = np.where(mode > 0, rot[1], rot[0])
    return float(np.max(np.abs(cop - edge)[adapting]))


def _trajectory_summary(key: tuple, tr, tau_ss: list | None, rot: list | None) -> dict:
    """What the claims read off one sampled trajectory."""
    pose, y, strategy, locked, push = key
    mode = np.nan_to_num(np.asarray(tr.mode, dtype=float)).astype(int)  # an empty cell: the default law
    changes = np.nonzero(np.diff(mode))[0]
    tau_err = None
    if tau_ss and len(tau_ss) == tr.tau.shape[1] and all(v is not None for v in tau_ss):
        tau_err = float(np.max(np.abs(tr.tau[-1] - np.asarray(tau_ss, dtype=float))))
    return {"pose": pose, "y_target": y, "strategy": strategy, "locked": locked, "push": push,
            "survived": tr.outcome.survived, "reason": tr.outcome.reason,
            "dt": float(tr.t[1] - tr.t[0]) if len(tr.t) > 1 else None, **_excursions(tr.q),
            "min_y_com": float(np.min(tr.com[:, 1])), "edge_error": _edge_error(tr.cop, mode, rot),
            "mode_changes": [[float(tr.t[i + 1]), int(mode[i]), int(mode[i + 1])] for i in changes],
            "tau_end_error": tau_err, "x_com_end_error": float(abs(tr.com[-1, 0] - tr.com[0, 0]))}


def _trajectory_checks(tables: dict, manifest: dict) -> dict:
    """A summary of every sampled trajectory (overshoot, CoP on the edge, switches, end state)."""
    if not tables.get("trajectories"):
        return {}
    rot = (manifest.get("robot") or {}).get("rot")
    tau_ss = {(r["pose"], r["y_target"]): [r.get(c) for c in POSES.names("tau_ss{}", POSES.links("q{}", r))]
              for r in _ok(tables["poses"])}
    return {"trajectory_checks": [_trajectory_summary(k, tr, tau_ss.get(k[:2]), rot)
                                  for k, tr in _trajectories(tables).items()]}


def _ankle_torques(tables: dict) -> dict:
    """The peak ankle torque [N m] of every simulated push (fixed or from a bound)."""
    rows = [{k: r.get(k) for k in ("pose", "y_target", "strategy", "push", "push_from", "reason", "peak_tau1")}
            | {"locked": bool(r.get("locked")), "survived": bool(r.get("survived"))}
            for r in _ok(tables["outcomes"]) if r.get("peak_tau1") is not None]
    return {"ankle_torque_peaks": rows} if rows else {}


def _setup(manifest: dict) -> dict:
    """The foot, the RoT and the pose search's symmetry tolerance, which some claims are judged against."""
    robot = manifest.get("robot") or {}
    setup = {k: list(robot[k]) for k in ("foot", "rot") if robot.get(k)}
    sym = ((manifest.get("config") or {}).get("optimiser") or {}).get("sym_tol")
    if sym is not None:
        setup["sym_tol"] = sym
    return {"setup": setup} if setup else {}


def headline_numbers(tables: dict, manifest: dict) -> dict:
    """The numbers the paper's claims are judged on, computed from this study's tables (what exists of them).

    Parameters
    ----------
    tables : dict
        The study's tables (name -> list of row dicts), as :func:`balance_opt.study.read_study` returns them.
    manifest : dict
        The study's manifest (its name, robot and config).

    Returns
    -------
    dict
        JSON-ready numbers (``numbers.json``): the study's name and one entry per kind of number the
        tables hold.
    """
    out: dict = {"study": manifest.get("name")}
    for part in (_gains_over_lqr, _own_pose_gains, _locked_gains, _recovery_effort, _pushes, _com_x, _atr_vs_utr,
                 _bound_rows, _pose_rows, _ankle_torques):
        out |= part(tables)
    return out | _trajectory_checks(tables, manifest) | _setup(manifest)


# ----------------------------------------------------------------- the claims

@dataclass(frozen=True)
class Claim:
    """One statement of the paper as a named check.

    Attributes
    ----------
    id : str
        A short stable name (``fig4c-utr``).
    where : str
        The figure or section of the paper that states it (``Fig. 4c``, ``Sec. VI``).
    statement : str
        The claim in words.
    paper : str
        The paper's numbers or words.
    check : callable
        ``check(studies) -> (verdict, ours, cause)`` on a :class:`Studies`, or None where the studies
        hold none of the data the claim reads (the claim is then left out).
    see : str
        The section of results/REPORT.md that discusses a difference (named after a cause).
    needs_data : bool
        False for a claim whose data no study's tables hold: it is listed (``not comparable``) beside
        the claims that could be judged, and left out where none could.
    """

    id: str
    where: str
    statement: str
    paper: str
    check: Callable[[Studies], tuple[str, str, str] | None]
    see: str = ""
    needs_data: bool = True

    @property
    def title(self) -> str:
        """The figure or section and the statement, as comparison.md shows them."""
        return f"{self.where}: {self.statement}"


@dataclass(frozen=True)
class Verdict:
    """A claim judged on the numbers of some studies: ``status`` one of :data:`VERDICTS`, our numbers
    in words and, for ``does not hold``, the measured cause."""

    claim: Claim
    status: str
    ours: str
    cause: str = ""


class Studies:
    """The numbers of several studies (name -> :func:`headline_numbers` of each, as in ``numbers.json``),
    read the way the claims need them: a kind of number from the first study that has it."""

    def __init__(self, numbers: dict[str, dict]):
        self.numbers = numbers

    def first(self, key: str):
        """The first study's numbers under ``key`` (None when no study has them)."""
        for n in self.numbers.values():
            if n.get(key):
                return n[key]
        return None

    def every(self, key: str) -> list:
        """The rows under ``key`` of every study, each distinct row once (the studies share tasks)."""
        seen, out = set(), []
        for n in self.numbers.values():
            for r in n.get(key) or []:
                k = repr(sorted(r.items()))
                if k not in seen:
                    seen.add(k)
                    out.append(r)
        return out

    def bounds(self, label: str, strategy: str) -> list[dict]:
        """The bounds of ``strategy`` (``atr@locked``: joint-locked) at the poses ``label``, by height."""
        for n in self.numbers.values():
            rows = (n.get("bound_rows") or {}).get(label, {}).get(strategy)
            if rows:
                return sorted(rows, key=lambda r: r["y"])
        return []

    def poses(self, label: str) -> list[dict]:
        """The poses of criterion ``label``, by height."""
        for n in self.numbers.values():
            rows = (n.get("pose_rows") or {}).get(label)
            if rows:
                return sorted(rows, key=lambda r: r["y"])
        return []

    def setup(self, key: str):
        """The first study's foot, RoT or symmetry tolerance (``setup``), or None."""
        return (self.first("setup") or {}).get(key)


_Result = tuple[str, str, str] | None


# ------------------------------------------------------------- words and numbers

def _p(v: float) -> str:
    return f"{round(100 * v) + 0:.0f} %"  # + 0: no "-0 %"


def _pct(r: dict | None) -> str:
    return "n/a" if not r else f"{_p(r['min'])} to {_p(r['max'])}"


def _mm(v: float) -> str:
    return f"{1000 * v + 0:.1f} mm"


def _ys(ys) -> str:
    return ", ".join(f"{y:g}" for y in ys) + " m" if ys else "none"


def _side(side: str) -> str:
    return "p+" if side == "p_plus" else "p-"


def _smaller(r: dict) -> float:
    return min(r["p_plus"], -r["p_minus"])


def _verdict(ok: bool) -> str:
    return "holds" if ok else "does not hold"


def _more(a: float, b: float, tol: float) -> bool:
    """abs(a) larger than abs(b) by more than the bisection tolerance."""
    return abs(a) > abs(b) + tol


def _spearman(a: list[float], b: list[float]) -> float:
    """Spearman's rank correlation (tied values ranked in their order of appearance)."""
    if len(a) < 3:
        return float("nan")
    ra, rb = np.argsort(np.argsort(a)), np.argsort(np.argsort(b))
    return float(np.corrcoef(ra, rb)[0, 1])


def _list(items: list[str], most: int = 4) -> str:
    return "; ".join(items[:most]) + (f"; and {len(items) - most} more" if len(items) > most else "")


# ------------------------------------------------------------- Fig. 4d-f: gains over LQR

def _gain_rows(st: Studies, labels, strategies=("atr", "utr")) -> list[dict]:
    """Every gain over LQR at the poses ``labels``: strategy, side, height, both bounds and what ended them."""
    out = []
    for label in labels:
        lqr = {r["y"]: r for r in st.bounds(label, "lqr")}
        for s in strategies:
            for r in st.bounds(label, s):
                b = lqr.get(r["y"])
                if b is None:
                    continue
                for side in ("p_plus", "p_minus"):
                    g = _gain(r[side], b[side])
                    if g is not None and math.isfinite(g):
                        lim = "limit_plus" if side == "p_plus" else "limit_minus"
                        out.append({"label": label, "strategy": s, "side": side, "y": r["y"], "gain": g,
                                    "ours": r[side], "lqr": b[side], "tol": max(r["tol"], b["tol"]),
                                    "limit": r[lim], "lqr_limit": b[lim]})
    return out


def _ended(a: str | None, b: str | None) -> str:
    """What ended two bounds (the first failing push just beyond each), in words."""
    if a is None or b is None:
        return ""
    return f", both ended by {a}" if a == b else f", ended by {a} and {b}"


def _where(g: dict, label: bool = False) -> str:
    """One gain in words, with what ended both bounds."""
    at = f" at {pose_name(g['label'])} poses" if label else ""
    ends = _ended(g["limit"], g["lqr_limit"])
    return (f"{_p(g['gain'])}, {g['strategy'].upper()}'s {_side(g['side'])} at {g['y']:g} m{at} "
            f"({abs(g['ours']):.2f} vs LQR's {abs(g['lqr']):.2f} kg m/s{ends})")


def _per_strategy(st: Studies, labels) -> str:
    """The gain range of each adapting strategy (MNP flagged as not in the paper)."""
    parts = []
    for s in ("atr", "utr", "mnp"):
        rows = _gain_rows(st, labels, (s,))
        if rows:
            tag = " (not in the paper)" if s == "mnp" else ""
            parts.append(f"{s.upper()}{tag} {_pct(_range([g['gain'] for g in rows]))}")
    return "; ".join(parts)


def _gain_range(labels: tuple[str, ...], lo: float | None, hi: float) -> Callable[[Studies], _Result]:
    """A check that the ATR and UTR gains at ``labels`` span lo to hi (lo None: only the largest is stated)."""
    def check(st: Studies) -> _Result:
        rows = _gain_rows(st, labels)
        if not rows:
            return None
        small, large = min(rows, key=lambda g: g["gain"]), max(rows, key=lambda g: g["gain"])
        many = len(labels) > 1
        misses = []
        if lo is not None and abs(small["gain"] - lo) > GAIN_TOL:
            misses.append(f"the smallest is {_where(small, many)}")
        if abs(large["gain"] - hi) > GAIN_TOL:
            misses.append(f"the largest is {_where(large, many)}" + _largest_gap(st, large, hi))
        ours = (f"{_p(small['gain'])} to {_p(large['gain'])}" if lo is not None else f"largest {_p(large['gain'])}")
        return _verdict(not misses), f"{ours} ({_per_strategy(st, labels)})", "; ".join(misses)
    return check


def _largest_gap(st: Studies, g: dict, hi: float) -> str:
    """Why our largest gain misses the paper's: what either bound would have to be, and the best pairing of
    the strategy's largest bound with LQR's smallest at these poses over all heights."""
    if g["gain"] >= hi:
        return ""
    need_lqr, need_s = abs(g["ours"]) / (1 + hi), abs(g["lqr"]) * (1 + hi)
    rows = st.bounds(g["label"], g["strategy"])
    best = max(rows, key=lambda r: abs(r[g["side"]]))
    weakest = min(st.bounds(g["label"], "lqr"), key=lambda r: abs(r[g["side"]]))
    pair = abs(best[g["side"]]) / abs(weakest[g["side"]]) - 1
    return (f"; {_p(hi)} would need LQR's {_side(g['side'])} at most {need_lqr:.2f} kg m/s there, or "
            f"{g['strategy'].upper()}'s at least {need_s:.2f}; even {g['strategy'].upper()}'s largest "
            f"{_side(g['side'])} at any of these poses ({abs(best[g['side']]):.2f} at {best['y']:g} m) over LQR's "
            f"smallest ({abs(weakest[g['side']]):.2f} at {weakest['y']:g} m) is {_p(pair)}: no pose of these tables "
            f"pairs a {g['strategy'].upper()} bound that large with an LQR bound that small")


def _outperform(st: Studies) -> _Result:
    """ATR and UTR beat LQR at every pose, height and side."""
    rows = _gain_rows(st, PAPER_POSES)
    if not rows:
        return None
    fails = [g for g in rows if not _more(g["ours"], g["lqr"], g["tol"])]
    ours = f"ATR and UTR above LQR at {len(rows) - len(fails)} of {len(rows)} (pose, height, side) triples"
    cause = ""
    if fails:
        ours += f", not at {len(fails)}"
        cause = "not above (within the bisection tolerance): " + _list([_where(g, True) for g in fails])
    return _verdict(not fails), ours, cause


def _curvatures(st: Studies, ys: set[float]) -> tuple[float, dict[str, float]]:
    """The curvature (least-squares parabola over y_CoM) of the least-effort CoM x [1/m] and of the bounds of
    LQR, ATR and UTR at those poses (p- signed) [kg m/s per m^2], over the heights ``ys``."""
    poses = [p for p in st.poses("effort") if p["y"] in ys]
    cx = float(np.polyfit([p["y"] for p in poses], [p["x_com"] for p in poses], 2)[0])
    curv = {}
    for s in PAPER_STRATEGIES:
        rows = [r for r in st.bounds("effort", s) if r["y"] in ys]
        for side in ("p_plus", "p_minus"):
            if len(rows) >= 3:
                curv[f"{s.upper()} {_side(side)}"] = float(np.polyfit([r["y"] for r in rows],
                                                                      [r[side] for r in rows], 2)[0])
    return cx, curv


def _bend(st: Studies) -> _Result:
    """The bounds at least-effort poses bend the other way round from the least-effort CoM x over height."""
    ys = {p["y"] for p in st.poses("effort")}
    if len(ys) < 3 or not st.bounds("effort", "lqr"):
        return None
    cx, curv = _curvatures(st, ys)
    if abs(cx) < 1e-6:
        return "does not hold", f"CoM x curvature {cx:+.3f} 1/m", "the least-effort CoM x does not bend"
    same = [k for k, c in curv.items() if c * cx >= 0]
    ours = (f"curvature over y_CoM (least-squares parabola, p- signed) of the CoM x {cx:+.3f} 1/m; of the bounds "
            + ", ".join(f"{k} {c:+.0f}" for k, c in curv.items()) + " kg m/s per m^2")
    if not same:
        return "holds", ours, ""
    cause = f"{', '.join(same)} bend the same way as the CoM x"
    # the heights where the settling test ends a bound (a slowly decaying mode) bend every curve
    clean = ys - {r["y"] for s in PAPER_STRATEGIES for r in st.bounds("effort", s)
                  if NOT_SETTLED in (r["limit_plus"], r["limit_minus"])}
    if 3 <= len(clean) < len(ys):
        cx2, curv2 = _curvatures(st, clean)
        same2 = [k for k, c in curv2.items() if c * cx2 >= 0]
        cause += (f"; over {min(clean):g}-{max(clean):g} m, where no bound is set by the settling test, the CoM x "
                  f"curvature is {cx2:+.3f} 1/m and {len(curv2) - len(same2)} of {len(curv2)} bounds bend the other "
                  f"way ({', '.join(same2) or 'none'} not)")
    return "does not hold", ours, cause


def _by_sign(label: str, better: str, side: str) -> Callable[[Studies], _Result]:
    """A check that ``better`` is more robust than the other of ATR/UTR on ``side`` at the poses ``label``
    (UTR on p+: except at the upright end, where ATR is)."""
    other = "utr" if better == "atr" else "atr"

    def check(st: Studies) -> _Result:
        a, b = {r["y"]: r for r in st.bounds(label, better)}, {r["y"]: r for r in st.bounds(label, other)}
        ys = sorted(set(a) & set(b))
        if not ys:
            return None
        wins = [y for y in ys if _more(a[y][side], b[y][side], max(a[y]["tol"], b[y]["tol"]))]
        if side == "p_minus":
            fails = [y for y in ys if y not in wins]
        else:  # the paper's exception: ATR more robust from about 0.90 to 0.96 m
            fails = [y for y in ys if (y in wins) == (y > UPRIGHT_END)]
        ours = f"{better.upper()} larger at {len(wins)} of {len(ys)} heights ({_ys(wins)})"
        cause = ""
        if fails:
            lim = "limit_plus" if side == "p_plus" else "limit_minus"
            cause = "not as stated at " + _list([
                f"{y:g} m ({better.upper()} {abs(a[y][side]):.2f}, {other.upper()} {abs(b[y][side]):.2f} kg m/s"
                f"{_ended(a[y][lim], b[y][lim])})" for y in fails])
        return _verdict(not fails), ours, cause
    return check


# ------------------------------------------------------------- Fig. 4c: each strategy at its own robust poses

def _own(st: Studies, s: str) -> list[tuple[float, float, float]]:
    """(height, min(p+, -p-) of ``s`` at its own robust pose, LQR's at its own) where both exist."""
    lqr = {r["y"]: _smaller(r) for r in st.bounds("robust-lqr", "lqr")}
    return [(r["y"], _smaller(r), lqr[r["y"]]) for r in st.bounds(f"robust-{s}", s) if r["y"] in lqr]


def _own_gain(s: str, lo: float, hi: float) -> Callable[[Studies], _Result]:
    """A check that ``s``'s own-pose gain of min(p+, -p-) over LQR's own spans lo to hi."""
    def check(st: Studies) -> _Result:
        rows = [(y, a / b - 1, a, b) for y, a, b in _own(st, s) if b]
        if not rows:
            return None
        small, large = min(rows, key=lambda r: r[1]), max(rows, key=lambda r: r[1])
        misses = [f"the {end} is {_p(g)} at {y:g} m ({a:.2f} vs LQR's {b:.2f} kg m/s)"
                  for end, (y, g, a, b), paper in (("smallest", small, lo), ("largest", large, hi))
                  if abs(g - paper) > GAIN_TOL]
        inside = [y for y, g, _, _ in rows if lo - GAIN_TOL <= g <= hi + GAIN_TOL]
        ours = f"{_p(small[1])} to {_p(large[1])} (within the paper's range at {len(inside)} of {len(rows)} heights)"
        return _verdict(not misses), ours, "; ".join(misses)
    return check


def _symmetric(st: Studies) -> _Result:
    """The bounds at each strategy's own robust poses are symmetric (J = (p+ + p-)^2 penalises asymmetry)."""
    tol = st.setup("sym_tol") or 0.05
    asym = {s: max(abs(r["p_plus"] + r["p_minus"]) for r in rows)
            for s in PAPER_STRATEGIES if (rows := st.bounds(f"robust-{s}", s))}
    if not asym:
        return None
    ours = "abs(p+ + p-) at most " + ", ".join(f"{v:.3f} ({s.upper()})" for s, v in asym.items()) + " kg m/s"
    bad = [s for s, v in asym.items() if v > tol + 1e-12]
    cause = (f"{', '.join(s.upper() for s in bad)} above the pose search's symmetry tolerance {tol:g} kg m/s"
             if bad else "")
    return _verdict(not bad), f"{ours} (symmetry tolerance {tol:g})", cause


def _atr_over_utr_own(st: Studies) -> _Result:
    """ATR at its own robust poses is more robust than UTR at its own, at every height."""
    atr = {y: a for y, a, _ in _own(st, "atr")}
    utr = {y: a for y, a, _ in _own(st, "utr")}
    ys = sorted(set(atr) & set(utr))
    if not ys:
        return None
    tol = max(r["tol"] for r in st.bounds("robust-atr", "atr"))
    fails = [y for y in ys if not _more(atr[y], utr[y], tol)]
    diffs = [atr[y] / utr[y] - 1 for y in ys]
    ours = (f"ATR's min(p+, -p-) above UTR's at {len(ys) - len(fails)} of {len(ys)} heights, by "
            f"{_p(min(diffs))} to {_p(max(diffs))}")
    cause = "not at " + _list([f"{y:g} m (ATR {atr[y]:.2f}, UTR {utr[y]:.2f} kg m/s)" for y in fails]) if fails else ""
    return _verdict(not fails), ours, cause


def _height_reaching(curve: list[tuple[float, float]], level: float) -> float | None:
    """The highest CoM height [m] at which a robustness ``curve`` (height, value) reaches ``level``
    (linear between the heights), None when it does not within the range."""
    pts = sorted(curve, reverse=True)  # upright first
    for i, (y, v) in enumerate(pts):
        if v >= level:
            if i == 0:
                return y
            y0, v0 = pts[i - 1]
            return y0 + (level - v0) / (v - v0) * (y - y0)
    return None


def _utr_crouched(st: Studies) -> _Result:
    """UTR needs a more crouched pose than ATR for the same robustness (each at its own robust poses)."""
    atr = [(y, a) for y, a, _ in _own(st, "atr")]
    utr = [(y, a) for y, a, _ in _own(st, "utr")]
    if not atr or not utr:
        return None
    reach = [(y, a, _height_reaching(utr, a)) for y, a in atr]
    fails = [(y, a, yu) for y, a, yu in reach if yu is not None and yu >= y - 1e-9]
    got = [f"ATR's {a:.1f} kg m/s ({y:g} m) at {yu:.2f} m" for y, a, yu in reversed(reach) if yu is not None]
    beyond = [y for y, _, yu in reach if yu is None]
    ours = ("UTR reaches " + (", ".join(got) if got else "none of ATR's values")
            + (f"; ATR's at {_ys(beyond)} not below {min(y for y, _ in utr):g} m (UTR's largest "
               f"{max(a for _, a in utr):.1f} kg m/s)" if beyond else ""))
    cause = "UTR as robust at a pose as high or higher: " + _list(
        [f"ATR's {a:.1f} kg m/s at {y:g} m reached by UTR at {yu:.2f} m" for y, a, yu in fails]) if fails else ""
    return _verdict(not fails), ours, cause


# ------------------------------------------------------------- Fig. 4a: CoM locations

def _com_ankle_vs_middle(st: Studies) -> _Result:
    """The least-effort CoM is nearer the ankle, the robust ones nearer the middle of the foot."""
    eff = {p["y"]: p["x_com"] for p in st.poses("effort")}
    robust = {lb: {p["y"]: p["x_com"] for p in st.poses(lb)} for lb in PAPER_POSES[1:]}
    robust = {lb: v for lb, v in robust.items() if v}
    if not eff or not robust:
        return None
    foot = st.setup("foot")
    mid = (foot[0] + foot[1]) / 2 if foot else None
    fails = [f"{pose_name(lb)} at {y:g} m ({_mm(x)} vs least-effort {_mm(eff[y])})"
             for lb, xs in robust.items() for y, x in xs.items() if y in eff
             and not (x > eff[y] and (mid is None or abs(x - mid) < abs(eff[y] - mid)))]
    ours = (f"least-effort {_mm(min(eff.values()))} to {_mm(max(eff.values()))}; "
            + "; ".join(f"{pose_name(lb)} {_mm(min(v.values()))} to {_mm(max(v.values()))}"
                        for lb, v in robust.items())
            + (f" (foot middle {_mm(mid)})" if mid is not None else ""))
    return _verdict(not fails), ours, ("not nearer the foot's middle than the least-effort CoM: " + _list(fails)
                                       if fails else "")


def _com_lqr_atr(st: Studies) -> _Result:
    """ATR-robust and LQR-robust poses put the CoM at the same x."""
    atr = {p["y"]: p["x_com"] for p in st.poses("robust-atr")}
    lqr = {p["y"]: p["x_com"] for p in st.poses("robust-lqr")}
    ys = sorted(set(atr) & set(lqr))
    if not ys:
        return None
    d = {y: atr[y] - lqr[y] for y in ys}
    worst = max(ys, key=lambda y: abs(d[y]))
    far = [y for y in ys if abs(d[y]) > SAME_X]
    ours = f"{_mm(min(d.values()))} to {_mm(max(d.values()))} (ATR minus LQR)"
    cause = (f"apart by more than {_mm(SAME_X)} at {len(far)} of {len(ys)} heights, most at {worst:g} m "
             f"({_mm(d[worst])}): both criteria maximise min(p+, -p-) on the symmetric poses, but of different "
             f"strategies' bounds, so their maximisers need not coincide") if far else ""
    return _verdict(not far), ours, cause


def _utr_diverges(st: Studies) -> _Result:
    """The UTR-robust CoM starts at the LQR/ATR one at the upright end, then moves to larger x."""
    utr = {p["y"]: p["x_com"] for p in st.poses("robust-utr")}
    ref = {lb: {p["y"]: p["x_com"] for p in st.poses(lb)} for lb in ("robust-lqr", "robust-atr")}
    ys = sorted(y for y in utr if all(y in r for r in ref.values()))
    if not ys:
        return None
    top = ys[-1]
    band = [ref[lb][top] for lb in ref]
    starts = min(band) - SAME_X <= utr[top] <= max(band) + SAME_X
    lower = {y: utr[y] - max(ref[lb][y] for lb in ref) for y in ys[:-1]}
    behind = [y for y, d in lower.items() if d <= SAME_X]
    ours = (f"at {top:g} m UTR {_mm(utr[top])} (LQR {_mm(ref['robust-lqr'][top])}, ATR {_mm(ref['robust-atr'][top])})"
            + (f"; below, UTR minus the larger of LQR/ATR {_mm(min(lower.values()))} to {_mm(max(lower.values()))}"
               if lower else ""))
    why = []
    if not starts:
        why.append(f"at {top:g} m the UTR-robust CoM is outside the LQR/ATR ones by more than {_mm(SAME_X)}")
    if behind:
        why.append(f"not further forward at {_ys(behind)}")
    return _verdict(starts and not behind), ours, "; ".join(why)


def _same_poses(st: Studies) -> _Result:
    """The robust poses of LQR and ATR are the same (joint angles)."""
    atr = {p["y"]: p for p in st.poses("robust-atr") if p["q"]}
    lqr = {p["y"]: p for p in st.poses("robust-lqr") if p["q"]}
    ys = sorted(set(atr) & set(lqr))
    if not ys:
        return None
    dq = {y: max(abs(a - b) for a, b in zip(atr[y]["q"], lqr[y]["q"])) for y in ys}
    dx = {y: abs(atr[y]["x_com"] - lqr[y]["x_com"]) for y in ys}
    worst = max(ys, key=lambda y: dq[y])
    far = [y for y in ys if dq[y] > SAME_Q]
    ours = f"largest joint-angle difference {min(dq.values()):.3f} to {max(dq.values()):.3f} rad over the heights"
    cause = (f"apart by more than {SAME_Q} rad at {len(far)} of {len(ys)} heights, most at {worst:g} m "
             f"({dq[worst]:.3f} rad) with the CoM x only {_mm(dx[worst])} apart: the poses of one CoM height form a "
             f"one-parameter family and the two criteria pick different members of it") if far else ""
    return _verdict(not far), ours, cause


# ------------------------------------------------------------- Fig. 5: the fixed pushes

def _fig5_pushes(st: Studies) -> dict[float, dict[str, dict]]:
    """The unlocked fixed pushes at the least-effort pose at 0.76 m: push -> strategy -> outcome."""
    out: dict[float, dict[str, dict]] = {}
    for r in st.first("pushes") or []:
        if r["pose"] == "effort" and abs(r["y_target"] - 0.76) < 1e-6 and not r["locked"]:
            out.setdefault(r["push"], {})[r["strategy"]] = r
    return out


def _outcomes(here: dict[str, dict]) -> str:
    order = strategy_order(here)
    return ", ".join(f"{s.upper()} {'recovers' if here[s]['survived'] else 'fails (' + str(here[s]['reason']) + ')'}"
                     for s in order)


def _paper_outcome(here: dict[str, dict]) -> bool:
    return ("lqr" in here and not here["lqr"]["survived"]
            and all(s in here and here[s]["survived"] for s in ("atr", "utr")))


def _fig5_45(st: Studies) -> _Result:
    """At 45 kg m/s LQR fails and ATR and UTR recover."""
    here = _fig5_pushes(st).get(45.0)
    if not here:
        return None
    if _paper_outcome(here):
        return "holds", _outcomes(here), ""
    bnd = {r["strategy"]: r["p_plus"] for r in st.first("bounds_at_pushes") or []
           if r["pose"] == "effort" and abs(r["y_target"] - 0.76) < 1e-6 and not r["locked"]}
    why = ["LQR recovers"] if "lqr" in here and here["lqr"]["survived"] else []
    for s in ("atr", "utr"):
        r = here.get(s)
        if r and not r["survived"]:
            end = f"{r['reason']}" + (f" at {r['t_fail']:.2f} s" if r.get("t_fail") is not None else "")
            why.append(f"{s.upper()}'s p+ at this pose is {bnd[s]:.2f} kg m/s{', below the push' * (bnd[s] < 45.0)} "
                       f"(the push ends in {end})" if s in bnd else f"{s.upper()}: the push ends in {end}")
    return "does not hold", _outcomes(here), "; ".join(why)


def _fig5_between(st: Studies) -> _Result:
    """The Fig. 5 outcome at a push between LQR's bound and the strategies' (the table's other pushes)."""
    pushes = {p: h for p, h in _fig5_pushes(st).items() if p != 45.0}
    if not pushes:
        return None
    good = [p for p, h in pushes.items() if _paper_outcome(h)]
    ours = "; ".join(f"{p:g} kg m/s: {_outcomes(h)}" for p, h in sorted(pushes.items(), reverse=True))
    cause = "" if good else "no other push of the table has LQR failing and both ATR and UTR recovering"
    return _verdict(bool(good)), ours, cause


def _recovered_runs(st: Studies, strategies=("atr", "utr"), locked: bool | None = False) -> list[dict]:
    return [r for r in st.every("trajectory_checks") if r["survived"] and r["strategy"] in strategies
            and (locked is None or bool(r["locked"]) == locked)]


def _run(r: dict) -> str:
    return f"{r['strategy'].upper()} at {r['push']:g} kg m/s, {r['y_target']:g} m"


def _cop_at_edge(st: Studies) -> _Result:
    """While ATR or UTR adapts the torques, the CoP is exactly on the RoT edge."""
    if not st.every("trajectory_checks"):
        return None
    runs = [r for r in _recovered_runs(st) if r["edge_error"] is not None]
    if not runs:
        return "not comparable", "no recovered ATR or UTR run with adapted torques in the trajectory tables", ""
    worst = max(runs, key=lambda r: r["edge_error"])
    ours = f"at most {worst['edge_error']:.1e} m off the edge ({'; '.join(_run(r) for r in runs)})"
    cause = f"{_run(worst)}: {_mm(worst['edge_error'])} off the edge" if worst["edge_error"] > EDGE_TOL else ""
    return _verdict(not cause), ours, cause


def _switch_text(r: dict | None) -> str:
    if not r:
        return "no trajectory"
    return ", ".join(f"{'back to the default law' if b == 0 else 'onto the edge'} at {t:.3f} s"
                     for t, _, b in r["mode_changes"]) or "no switch"


def _switch_back(st: Studies) -> _Result:
    """UTR switches back to the default law about 0.05 s earlier than ATR."""
    both = {p: h for p, h in _fig5_pushes(st).items()
            if all(s in h and h[s]["survived"] and h[s].get("last_switch_s") is not None for s in ("atr", "utr"))}
    if not both:
        return None
    p = 45.0 if 45.0 in both else max(both)
    atr, utr = both[p]["atr"]["last_switch_s"], both[p]["utr"]["last_switch_s"]
    early = atr - utr
    when = f"{abs(early):.3f} s {'earlier' if early > 0 else 'later'}" if early else "at the same time"
    ours = f"at {p:g} kg m/s ATR {atr:.3f} s, UTR {utr:.3f} s: UTR {when}"
    ok = SWITCH_ABOUT[0] < early <= SWITCH_ABOUT[1]
    cause = ""
    if not ok:
        runs = {r["strategy"]: r for r in st.every("trajectory_checks") if r["push"] == p and not r["locked"]
                and r["pose"] == "effort" and abs(r["y_target"] - 0.76) < 1e-6}
        cause = f"UTR: {_switch_text(runs.get('utr'))}; ATR: {_switch_text(runs.get('atr'))}"
    return _verdict(ok), ours, cause


def _converge(st: Studies) -> _Result:
    """The switching happens within the first second; then torques and CoM x reach their steady state."""
    if not st.every("trajectory_checks"):
        return None
    runs = [r for r in _recovered_runs(st) if r["tau_end_error"] is not None]
    if not runs:
        return "not comparable", "no recovered ATR or UTR run with the steady-state torques in the tables", ""
    last = {_run(r): max((t for t, _, _ in r["mode_changes"]), default=0.0) for r in runs}
    late = [k for k, t in last.items() if t >= 1.0]
    off = [_run(r) for r in runs if r["tau_end_error"] > SETTLED_TAU or r["x_com_end_error"] > SETTLED_X]
    ours = (f"last switch {', '.join(f'{t:.3f} s ({k})' for k, t in last.items())}; at the end torques within "
            f"{max(r['tau_end_error'] for r in runs):.1e} N m of steady state, CoM x within "
            f"{max(r['x_com_end_error'] for r in runs):.1e} m")
    cause = "; ".join(filter(None, [f"switching after 1 s: {', '.join(late)}" if late else "",
                                    f"not at the steady state at the end: {', '.join(off)}" if off else ""]))
    return _verdict(not cause), ours, cause


# ------------------------------------------------------------- Fig. 6: effort and robustness

def _fig6_points(st: Studies, label: str, s: str) -> dict[float, tuple[float, float]]:
    """Height -> (steady-state effort, min(p+, -p-)) of strategy ``s`` at the poses ``label``."""
    return {r["y"]: (r["effort"], _smaller(r)) for r in st.bounds(label, s) if r.get("effort") is not None}


def _sse_least_robust(st: Studies) -> _Result:
    """The least-effort pose needs the least effort and gives the smallest robustness margin."""
    fails: list[str] = []
    vals: dict[str, list[float]] = {}
    for s in ("atr", "utr"):
        eff = _fig6_points(st, "effort", s)
        for lb in ("robust-atr", "robust-utr"):
            other = _fig6_points(st, lb, s)
            for y in sorted(set(eff) & set(other)):
                vals.setdefault(s, []).append(eff[y][1])
                if not (eff[y][0] <= other[y][0] and eff[y][1] < other[y][1]):
                    fails.append(f"{s.upper()} at {y:g} m: {eff[y][1]:.2f} kg m/s at effort {eff[y][0]:.0f} "
                                 f"vs {other[y][1]:.2f} at {other[y][0]:.0f} ({pose_name(lb)})")
    if not vals:
        return None
    robust = [_smaller(r) for lb in ("robust-atr", "robust-utr") for s in ("atr", "utr") for r in st.bounds(lb, s)]
    ours = ("least-effort poses' min(p+, -p-) " + ", ".join(f"{s.upper()} {min(v):.1f} to {max(v):.1f}"
                                                             for s, v in vals.items())
            + f" kg m/s; at the robust poses {min(robust):.1f} to {max(robust):.1f}")
    return _verdict(not fails), ours, ("not the least robust: " + _list(fails) if fails else "")


def _atr_pose_cheap(st: Studies) -> _Result:
    """The ATR-robust pose buys much robustness (ATR) for a little extra effort over the least-effort pose."""
    eff, rob = _fig6_points(st, "effort", "atr"), _fig6_points(st, "robust-atr", "atr")
    ys = sorted(set(eff) & set(rob))
    if not ys or not all(eff[y][0] and eff[y][1] for y in ys):
        return None
    re = {y: rob[y][0] / eff[y][0] for y in ys}
    rr = {y: rob[y][1] / eff[y][1] for y in ys}
    fails = [y for y in ys if rr[y] <= re[y]]
    ours = (f"min(p+, -p-) x{min(rr.values()):.2f} to x{max(rr.values()):.2f} for effort x{min(re.values()):.2f} "
            f"to x{max(re.values()):.2f}; more robustness than effort, relatively, at {len(ys) - len(fails)} of "
            f"{len(ys)} heights")
    cause = "not at " + _list([f"{y:g} m (effort x{re[y]:.2f}, {eff[y][0]:.0f} to {rob[y][0]:.0f} N^2 m^2, "
                               f"for min(p+, -p-) x{rr[y]:.2f}, {eff[y][1]:.2f} to {rob[y][1]:.2f} kg m/s)"
                               for y in fails]) if fails else ""
    return _verdict(not fails), ours, cause


def _trend(st: Studies) -> _Result:
    """More crouched poses need more effort and are more robust (each robust criterion with its strategy)."""
    parts, fails = [], []
    for s in ("atr", "utr"):
        pts = _fig6_points(st, f"robust-{s}", s)
        ys = sorted(pts)
        if len(ys) < 3:
            continue
        re = _spearman(ys, [pts[y][0] for y in ys])
        rr = _spearman(ys, [pts[y][1] for y in ys])
        lo, hi = pts[ys[0]], pts[ys[-1]]
        parts.append(f"{s.upper()}-robust ({s.upper()}): from {ys[-1]:g} to {ys[0]:g} m min(p+, -p-) {hi[1]:.1f} to "
                     f"{lo[1]:.1f} kg m/s, effort {hi[0]:.0f} to {lo[0]:.0f} N^2 m^2 (rank correlation with "
                     f"y_CoM {rr:+.2f} and {re:+.2f})")
        if not (rr <= TREND and re <= TREND):
            fails.append(f"{s.upper()}-robust: rank correlations {rr:+.2f} (robustness) and {re:+.2f} (effort)")
    if not parts:
        return None
    return _verdict(not fails), "; ".join(parts), "; ".join(fails)


def _best_compromise(st: Studies) -> _Result:
    """The ATR-robust poses (with ATR) lie on the effort/robustness front of Fig. 6."""
    pts = [(lb, s, y, e, r) for lb in ("effort", "robust-atr", "robust-utr") for s in ("atr", "utr")
           for y, (e, r) in _fig6_points(st, lb, s).items()]
    if not any(p[0] == "robust-atr" and p[1] == "atr" for p in pts):
        return None

    def dominated(p) -> bool:
        return any(q[3] <= p[3] and q[4] >= p[4] and (q[3] < p[3] or q[4] > p[4]) for q in pts)

    front = [p for p in pts if not dominated(p)]
    mine = [p for p in pts if p[0] == "robust-atr" and p[1] == "atr"]
    off = [p for p in mine if p not in front]
    others = [f"{pose_name(p[0])} ({p[1].upper()}) at {p[2]:g} m" for p in front if p not in mine]
    ours = (f"{len(mine) - len(off)} of {len(mine)} ATR-robust (ATR) points on the front of least effort for a "
            f"robustness; the front's other points: {', '.join(others) or 'none'}")
    cause = "dominated: " + _list([f"{p[2]:g} m" for p in off]) if off else ""
    return _verdict(not off), ours, cause


# ------------------------------------------------------------- Fig. 7: the joint-locked model

def _locked(st: Studies) -> _Result:
    """Joint-locked ATR withstands at least 46 % larger pushes than unlocked LQR (least-effort poses)."""
    v = (st.first("locked_gains") or {}).get("atr_locked_vs_lqr_unlocked@effort")
    if not v:
        return None
    ok = v["min"] >= 0.46 - GAIN_TOL
    return _verdict(ok), f"{_pct(v)} (smallest {_p(v['min'])})", "" if ok else f"the smallest gain is {_p(v['min'])}"


def _recovery(st: Studies) -> _Result:
    """The recovery effort of locked ATR is significantly smaller than unlocked LQR's."""
    rec = st.first("recovery_effort_vs_lqr_unlocked") or {}
    v = rec.get("atr_locked")
    if not v:
        return None
    e = v["effort_ratio"]
    ours = (f"{e['min']:.2f} to {e['max']:.2f} (integral of squared torques); "
            f"{_fmt_range(v['effort_rel_ratio'])} above steady state")
    survived = v["all_survived"] and rec.get("lqr_unlocked_all_survived", True)
    ok = survived and e["max"] <= SIGNIFICANT
    cause = "" if ok else ("not every run recovers" if not survived else f"the ratio reaches {e['max']:.2f}")
    return _verdict(ok), ours, cause


def _fmt_range(r: dict | None) -> str:
    return "n/a" if not r else f"{r['min']:.2f} to {r['max']:.2f}"


# ------------------------------------------------------------- Sec. VI

def _no_overshoot(st: Studies) -> _Result:
    """The closed loop does not overshoot while it counteracts a push (recovered LQR, ATR and UTR runs)."""
    if not st.every("trajectory_checks"):
        return None

    def fractions(r: dict) -> list[tuple[float, int]]:
        return [(o / abs(e), j + 1) for j, (e, o) in enumerate(zip(r["excursion"], r["overshoot"]))
                if e is not None and o is not None and abs(e) >= MIN_EXCURSION]

    runs = [(r, fractions(r)) for r in _recovered_runs(st, PAPER_STRATEGIES, None)]
    runs = [(r, f) for r, f in runs if f]
    if not runs:
        return "not comparable", "no recovered LQR, ATR or UTR trajectory with joint angles in the tables", ""
    worst = max(((r, f, j) for r, fs in runs for f, j in fs), key=lambda x: x[1])
    ours = (f"largest overshoot {_p(worst[1])} of the joint's largest excursion over {len(runs)} recovered "
            f"run(s): {'; '.join(_run(r) for r, _ in runs)}")
    mnp = [max(f for f, _ in fractions(r)) for r in _recovered_runs(st, ("mnp",), None) if fractions(r)]
    if mnp:
        ours += f" (MNP, not in the paper: up to {_p(max(mnp))})"
    r, f, j = worst
    cause = (f"{_run(r)}: joint {j} passes its setpoint by {r['overshoot'][j - 1]:.3f} rad after an excursion of "
             f"{abs(r['excursion'][j - 1]):.3f} rad") if f > OVERSHOOT else ""
    return _verdict(not cause), ours, cause


def _peak_ankle(st: Studies) -> _Result:
    """The most extreme ankle torque of all simulations is close to 200 N m."""
    rows = [r for r in st.every("ankle_torque_peaks") if r["strategy"] in PAPER_STRATEGIES]
    if not rows:
        return None
    rec = [r for r in rows if r["survived"]]
    if not rec:
        return "not comparable", "no recovered LQR, ATR or UTR push in the tables", ""
    top = max(rec, key=lambda r: abs(r["peak_tau1"]))
    per = {s: max(abs(r["peak_tau1"]) for r in rec if r["strategy"] == s)
           for s in strategy_order({r["strategy"] for r in rec})}
    ours = (f"{abs(top['peak_tau1']):.1f} N m over {len(rec)} recovered pushes (largest per strategy: "
            + ", ".join(f"{s.upper()} {v:.1f}" for s, v in per.items()) + ")")
    ok = abs(abs(top["peak_tau1"]) - 200.0) <= TORQUE_CLOSE * 200.0
    cause = ""
    if not ok:
        tr = [t for t in st.every("trajectory_checks") if all(t[k] == top[k] for k in
                                                              ("pose", "y_target", "strategy", "locked", "push"))]
        squat = (f"; that run squats, its CoM down to y_CoM = {tr[0]['min_y_com']:.2f} m from {top['y_target']:g} m"
                 if tr else "")
        cause = f"the largest is {top['strategy'].upper()}'s at {top['push']:g} kg m/s, {top['y_target']:g} m{squat}"
    return _verdict(ok), ours, cause


def _no_chatter(st: Studies) -> _Result:
    """The simple switching law works: it does not chatter between the strategies and the default law."""
    if not st.every("trajectory_checks"):
        return None
    runs = _recovered_runs(st)
    if not runs:
        return "not comparable", "no recovered ATR or UTR trajectory in the tables", ""
    back = {_run(r): sum(1 for _, a, b in r["mode_changes"][1:] if a == 0 and b != 0) for r in runs}
    dt = min(r["dt"] for r in runs if r["dt"]) if any(r["dt"] for r in runs) else None
    ours = ("returns to the RoT edge after a switch back: " + ", ".join(f"{n} ({k})" for k, n in back.items())
            + (f", in samples every {1000 * dt:.0f} ms" if dt else ""))
    many = [k for k, n in back.items() if n > CHATTER]
    return _verdict(not many), ours, ("chattering: " + ", ".join(many) if many else "")


def _not_in_tables(why: str) -> Callable[[Studies], _Result]:
    def check(st: Studies) -> _Result:
        return "not comparable", why, ""
    return check


# ------------------------------------------------------------- the list, in the paper's order

_WHY = "Why the numbers differ, one by one"
_FIG5 = "Beyond the paper: Fig. 5's claim, one modelling choice at a time"


def _sign_claims() -> list[Claim]:
    out = []
    for label, fig in (("effort", "4d"), ("robust-atr", "4e"), ("robust-utr", "4f")):
        out.append(Claim(f"atr-negative@{label}", f"Fig. {fig}",
                         f"ATR more robust than UTR to negative pushes ({pose_name(label)} poses)", "always",
                         _by_sign(label, "atr", "p_minus"), see=_WHY))
        out.append(Claim(f"utr-positive@{label}", f"Fig. {fig}",
                         f"UTR more robust than ATR to positive pushes ({pose_name(label)} poses)",
                         "yes, except y_CoM ~ 0.90-0.96 m (there ATR)", _by_sign(label, "utr", "p_plus"), see=_WHY))
    return out


CLAIMS: tuple[Claim, ...] = (
    Claim("lqr-weights", "Sec. II", "the LQR gains hardly depend on the weights", "the same gains for a broad range "
          "of weights", _not_in_tables("one weighting in these tables (results/beyond/fig5_claim varies it for "
                                       "Fig. 5)"), needs_data=False),
    Claim("fig4a-ankle-middle", "Fig. 4a", "the least-effort CoM is close over the ankle, the robust ones closer "
          "over the middle of the foot (CoM x)", "yes", _com_ankle_vs_middle),
    Claim("fig4a-lqr-atr-com", "Fig. 4a", "CoM x of ATR-robust minus LQR-robust poses", "0 (same within resolution)",
          _com_lqr_atr, see=_WHY),
    Claim("fig4a-utr-diverges", "Fig. 4a", "the UTR-robust CoM starts at the LQR/ATR one at the upper end of "
          "y_CoM, then diverges towards larger x", "yes, slightly", _utr_diverges),
    Claim("fig5-45", "Fig. 5", "push 45 kg m/s at y_CoM = 0.76 m, least-effort pose", "LQR fails, ATR and UTR recover",
          _fig5_45, see=_FIG5),
    Claim("fig5-between", "Fig. 5", "the same outcome at the table's other pushes at that pose (between LQR's "
          "bound and the strategies')", "LQR fails, ATR and UTR recover (shown at 45 kg m/s)", _fig5_between),
    Claim("fig5-cop-edge", "Fig. 5b", "while ATR or UTR adapts the torques the CoP is exactly on the RoT edge",
          "at the edge, 0.18 m", _cop_at_edge),
    Claim("fig5-switch-back", "Fig. 5b", "UTR switches back to the default law earlier than ATR",
          "about 0.05 s earlier", _switch_back, see=_WHY),
    Claim("fig5-converge", "Fig. 5a-b", "the switching happens within the first second, then torques and CoM x "
          "converge to their steady-state values", "yes", _converge),
    Claim("fig4-outperform", "Figs. 4d-f", "ATR and UTR outperform LQR for all poses, for both negative and "
          "positive pushes", "always", _outperform, see=_WHY),
    Claim("fig4d-range", "Fig. 4d", "gain of ATR and UTR over LQR (magnitude ratio - 1, p+ and p-) at least "
          "steady-state effort poses", "10 % to 77 %", _gain_range(("effort",), 0.10, 0.77), see=_WHY),
    Claim("fig4d-bend", "Fig. 4d", "the bounds at least-effort poses bend the other way round from their CoM x "
          "over y_CoM", "yes", _bend),
    Claim("fig4e-range", "Fig. 4e", "gain of ATR and UTR over LQR (magnitude ratio - 1, p+ and p-) at ATR-robust "
          "poses", "10 % to 77 %", _gain_range(("robust-atr",), 0.10, 0.77), see=_WHY),
    Claim("fig4f-largest", "Fig. 4f", "largest gain of ATR and UTR over LQR (magnitude ratio - 1, p+ and p-) at "
          "UTR-robust poses, the largest overall", "149 %", _gain_range(("robust-utr",), None, 1.49), see=_WHY),
    Claim("fig4-all-range", "Figs. 4d-f", "range of all relative gains of ATR and UTR", "10 % to 149 %",
          _gain_range(("effort", "robust-atr", "robust-utr"), 0.10, 1.49), see=_WHY),
    *_sign_claims(),
    Claim("fig4c-utr", "Fig. 4c", "UTR at its own robust poses vs LQR at its own, gain of min(p+, -p-)",
          "39 % to 57 %", _own_gain("utr", 0.39, 0.57), see=_WHY),
    Claim("fig4c-atr", "Fig. 4c", "ATR at its own robust poses vs LQR at its own, gain of min(p+, -p-)",
          "51 % to 74 %", _own_gain("atr", 0.51, 0.74), see=_WHY),
    Claim("fig4c-symmetric", "Fig. 4c", "the bounds at each strategy's own robust poses are symmetric", "yes (by "
          "the cost J)", _symmetric),
    Claim("fig4c-atr-over-utr", "Fig. 4c", "at their own robust poses ATR is more robust than UTR",
          "slightly, at every height", _atr_over_utr_own),
    Claim("fig4c-utr-crouched", "Fig. 4c", "UTR needs a more crouched pose than ATR for the same robustness",
          "yes", _utr_crouched),
    Claim("fig6-sse-least", "Fig. 6", "the least-effort pose is the cheapest and the least robust (ATR, UTR)",
          "yes", _sse_least_robust),
    Claim("fig6-atr-cheap", "Fig. 6", "the ATR-robust pose raises robustness (ATR) significantly for a little more "
          "effort: by a larger factor than the effort", "yes", _atr_pose_cheap, see=_WHY),
    Claim("fig6-trend", "Fig. 6", "more crouched poses need more effort and are more robust", "yes (the trend)",
          _trend),
    Claim("fig6-best-compromise", "Fig. 6", "the ATR-robust poses are the best compromise: on the front of least "
          "effort for a robustness", "yes", _best_compromise),
    Claim("fig7a-locked", "Fig. 7a", "joint-locked ATR vs unlocked LQR at least steady-state effort poses, gains "
          "over heights and sides", ">= 46 %", _locked),
    Claim("fig7b-effort", "Fig. 7b", "recovery effort of locked ATR / unlocked LQR at push = LQR p+",
          "significantly smaller (< 1)", _recovery),
    Claim("sec5-same-poses", "Sec. V", "the robust poses of LQR and ATR are the same (joint angles)",
          "the same within numerical resolution", _same_poses),
    Claim("sec6-no-overshoot", "Sec. VI", "the closed loop does not overshoot while counteracting a push "
          "(crouched poses)", "no overshoot", _no_overshoot),
    Claim("sec6-peak-ankle-torque", "Sec. VI", "the most extreme ankle torque of all simulations (recovered pushes)",
          "close to 200 N m", _peak_ankle, see=_WHY),
    Claim("sec6-no-chattering", "Sec. VI", "the simple switching law worked well: no chattering", "no chattering",
          _no_chatter),
    Claim("sec6-foot-size", "Sec. VI", "ATR outperforms UTR on a small base of support, UTR ATR on a large one",
          "yes", _not_in_tables("one foot and RoT in these tables (results/beyond/foot varies the RoT)"),
          needs_data=False),
)


def check_claims(numbers: dict[str, dict]) -> list[Verdict]:
    """Judge every claim of :data:`CLAIMS` on the numbers of the given studies.

    Parameters
    ----------
    numbers : dict
        Study name -> its :func:`headline_numbers` (as written to ``numbers.json``).

    Returns
    -------
    list of Verdict
        One per claim the studies hold data for, in the paper's order, and the claims no table can
        decide (``not comparable``) where at least one claim could be judged; empty when none could.
    """
    st = Studies(numbers)
    results = [(claim, claim.check(st)) for claim in CLAIMS]
    if not any(got is not None for claim, got in results if claim.needs_data):
        return []
    return [Verdict(claim, got[0], got[1], _cause(claim, got[2]) if got[0] == "does not hold" else "")
            for claim, got in results if got is not None]


def _cause(claim: Claim, cause: str) -> str:
    return f"{cause} (results/REPORT.md, \"{claim.see}\")" if claim.see else cause


def comparison_rows(numbers: dict[str, dict]) -> list[tuple[str, str, str]]:
    """(claim, paper, ours) for every claim :func:`check_claims` lists."""
    return [(v.claim.title, v.claim.paper, v.ours) for v in check_claims(numbers)]


def count_line(verdicts: list[Verdict]) -> str:
    """The line that counts the verdicts (``k hold, m do not hold, j not comparable``)."""
    n = {s: sum(1 for v in verdicts if v.status == s) for s in VERDICTS}
    return (f"{len(verdicts)} claims: {n['holds']} hold, {n['does not hold']} do not hold, "
            f"{n['not comparable']} not comparable.")


def _not_in_paper(numbers: dict[str, dict]) -> list[str]:
    """Our numbers beside the claims that the paper does not state (MNP, locked models at other poses)."""
    st = Studies(numbers)
    lines = []
    own = (st.first("own_pose_gains") or {}).get("mnp")
    if own:
        lines.append(f"- Fig. 4c: MNP at its own robust poses vs LQR at its own, gain of min(p+, -p-): "
                     f"{_pct(own['smaller'])}")
    for key, v in sorted((st.first("locked_gains") or {}).items()):
        s, label = key.split("_locked_vs_lqr_unlocked@")
        if key != "atr_locked_vs_lqr_unlocked@effort":
            lines.append(f"- Fig. 7a: joint-locked {s.upper()} vs unlocked LQR at {pose_name(label)} poses: {_pct(v)}")
    return lines


def _cell(text: str) -> str:
    return text.replace("|", "/")  # a "|" would split the table cell


def write_comparison(folder: str | Path, numbers: dict[str, dict]) -> Path:
    """Write ``comparison.md``: every claim of the paper with its verdict and the numbers on both sides.

    Parameters
    ----------
    folder : str or Path
        Where to write it.
    numbers : dict
        Study name -> its :func:`headline_numbers` (as written to ``numbers.json``).

    Returns
    -------
    Path
        The file written.
    """
    folder = Path(folder)
    verdicts = check_claims(numbers)
    lines = ["# Paper vs this run (generated by balance-opt; do not edit)", ""]
    if not verdicts:
        lines += ["| claim | paper | ours |", "| --- | --- | --- |",
                  "| (no number of the paper is computed by this study) | | |"]
    else:
        lines += ["Each claim of the paper is checked against this run's tables: **holds**, **does not hold** (with "
                  "the measured cause) or **not comparable** (the tables do not hold what would decide it). The "
                  "discussion is in results/REPORT.md. Judged with: " + TOLERANCES + ".", "",
                  "| claim | paper | ours |", "| --- | --- | --- |"]
        for v in verdicts:
            ours = v.ours + (f". **Cause:** {v.cause}" if v.cause else "")
            lines.append(f"| **{v.status}** `{v.claim.id}` {_cell(v.claim.title)} | {_cell(v.claim.paper)} | "
                         f"{_cell(ours)} |")
        lines += ["", count_line(verdicts)]
        extra = _not_in_paper(numbers)
        if extra:
            lines += ["", "Not claims of the paper (ours only):", "", *extra]
    path = folder / "comparison.md"
    with atomic_write(path, root=folder) as fh:  # no symbolic link under the folder is followed
        fh.write("\n".join(lines) + "\n")
    return path
