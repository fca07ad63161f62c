"""The ``balance-opt bench`` command: the benchmark's figures as text or JSON."""

from __future__ import annotations

import sys

from balance_opt.cli.common import STRATEGY_HELP, emit
from balance_opt.errors import UsageError

MAX_MAP_SIZE = 400  # the largest --map: 160,000 cells a method


def cmd_bench(args) -> None:
    from balance_opt.analysis.bench import run_bench

    log = (lambda *a, **k: print(*a, file=sys.stderr, **k)) if args.json else print
    from balance_opt._util.executors import check_workers
    from balance_opt._util.limits import MAX_REPEATS, MAX_STARTS

    for flag, value, lo, hi in (("--repeats", args.repeats, 1, MAX_REPEATS),
                                ("--pose-scan", args.pose_scan, 0, MAX_STARTS), ("--map", args.map, 0, MAX_MAP_SIZE)):
        if not lo <= value <= hi:
            raise UsageError(f"{flag} must be a whole number from {lo} to {hi:,}, got {value}")
    check_workers(args.workers)
    out = run_bench(strategy=args.strategy, repeats=args.repeats, numpy_bound=not args.no_numpy_bound,
                    workers=args.workers, progress=log, poses=not args.no_poses, pose_scan=args.pose_scan,
                    scaling=not args.no_scaling, viability=args.viability, map_size=args.map)
    lines = [
        "",
        f"three-link Atlas at the bench pose q = {[round(v, 4) for v in out['pose']]} rad (bench.BENCH_POSE), "
        f"{out['strategy'].upper()}, {out['horizon_s']:g} s horizon, dt {out['dt_s']:g} s",
        f"  one simulation:  {out['sim_ms']:8.2f} ms compiled   {out['numpy_sim_ms']:10.1f} ms numpy   "
        f"ratio {out['sim_ratio']:7.0f}x",
    ]
    if out["numpy_bound_ms"]:
        lines.append(f"  one bound pair:  {out['bound_ms']:8.2f} ms compiled   "
                     f"{out['numpy_bound_ms']:10.1f} ms numpy   ratio {out['bound_ratio']:7.0f}x  "
                     f"(continuous-time bounds; fixed-step reference path {out['bound_reference_ratio']:.0f}x)")
    lines.append(f"  simulator set-up for a new pose (LQR design): {out['setup_ms']:.1f} ms")
    lines.append("  bound pairs at the bench pose (tol 0.01 kg m/s, monotonicity check), continuous / fixed / "
                 "reference:")
    lines += _bound_table(out["bounds"], "strategy")
    effort = dict(out.get("bounds_effort") or {})
    if effort:
        pose = effort.pop("pose")
        lines.append(f"  bound pairs at the least-effort pose at y_CoM 0.76 m, q = {[round(v, 4) for v in pose]} rad "
                     f"(each law designed there):")
        lines += _bound_table(effort, "strategy")[1:]
    ctl = out.get("controllers") or {}
    if ctl:
        lines.append(f"  bound pairs of each default law alone (strategy lqr, tol 0.01), beside ATR on LQR's "
                     f"{ctl['atr']['ms']:.1f} ms:")
        for name, row in ctl.items():
            if name != "atr":
                lines.append(f"    {name:10s} {row['ms']:8.1f} ms  {row['atr_ratio']:5.1f}x ATR  "
                             f"p+ {row['p_plus']:8.3f}  p- {row['p_minus']:8.3f} kg m/s")
    for n, rows in out.get("scaling", {}).items():
        lines.append(f"  chain of {n} link{'s' if n > 1 else ''} (bench.chain_robot):")
        lines += _bound_table(rows, "strategy")[1:]
    lines.append(f"  batch throughput: {out['batch_sims_per_s']:.0f} simulations/s on {out['workers']} processes")
    if out.get("poses"):
        lines.append("  robust poses (y_CoM 0.76 m, opt_tol 0.001): search, then with a dense-scan certificate:")
        lines.append(f"    {'strategy':10s} {'s':>6s} {'evals':>6s}  {'status':27s} {'min(p+,-p-)':>11s}  {'scan':>5s} "
                     f"{'s':>6s} {'scan best':>9s} {'search gap':>10s}")
    for name, r in out.get("poses", {}).items():
        scan = (f"{r['scan_poses']:5d} {r['seconds_with_scan']:6.1f} {r['scan_smaller']:9.3f} {r['search_gap']:10.3f}"
                if r["scan_poses"] else "")
        lines.append(f"    {name:10s} {r['seconds']:6.1f} {r['evaluations']:6d}  {r['status']:27s} "
                     f"{r['smaller']:11.3f}  {scan}")
    v = out.get("viability")
    if v:
        lines.append(f"  one certified viability side (p+, least-effort pose at 0.76 m): cold "
                     f"{v['cold']['seconds']:.1f} s "
                     f"(first solve {v['cold']['solve_s']:.1f} s, {v['cold']['attempts']} tracked), warm-started from "
                     f"0.75 m {v['warm']['seconds']:.1f} s (first solve {v['warm']['solve_s']:.1f} s); p+ "
                     f"{v['cold']['bound']:.3f} / {v['warm']['bound']:.3f} kg m/s")
    mp = out.get("map")
    if mp:
        c, f = mp["continuous"], mp["fixed"]
        lines.append(f"  a {mp['size']} x {mp['size']} survival map (LQR, push x push height, 0.76 m pose) on "
                     f"{mp['workers']} processes: continuous {c['seconds']:.1f} s, fixed {f['seconds']:.1f} s "
                     f"({f['seconds'] / c['seconds']:.1f}x); survived {100 * c['survived']:.1f} / "
                     f"{100 * f['survived']:.1f} % of the cells")
    lines.append("  model functions, one call [us]: " + ", ".join(f"{k} {v:.1f}" for k, v in out["api_us"].items()))
    emit(args, out, "\n".join(lines))


def _bound_table(rows: dict, key: str) -> list[str]:
    """The lines of a table of bound pairs by method (a header, then one line per row)."""
    lines = [f"    {key:10s} {'ms: cont / fixed / ref':>24s} {'ref/cont':>8s}  {'sims':>14s}  "
             f"{'steps/sim':>16s}  {'p+ cont / fixed / ref':>26s}  {'p- cont / fixed / ref':>26s}"]
    for name, row in rows.items():
        c, f, r = row["continuous"], row["fixed"], row["reference"]
        lines.append(f"    {str(name):10s} {c['ms']:7.2f}/{f['ms']:7.2f}/{r['ms']:<8.2f} {row['ratio']:7.1f}x  "
                     f"{c['simulations']:4d}/{f['simulations']:4d}/{r['simulations']:<4d}  "
                     f"{c['steps_per_simulation']:5.0f}/{f['steps_per_simulation']:5.0f}/"
                     f"{r['steps_per_simulation']:<5.0f}  {c['p_plus']:8.3f}/{f['p_plus']:8.3f}/{r['p_plus']:<8.3f}  "
                     f"{c['p_minus']:8.3f}/{f['p_minus']:8.3f}/{r['p_minus']:<8.3f}")
    return lines


def add_commands(sub) -> None:
    """Add the command to the subcommands ``sub`` of ``balance-opt``."""
    p = sub.add_parser("bench", help="time the compiled path against plain numpy + scipy",
                       description="Benchmark: one simulation, bound pairs per strategy by the continuous-time, the "
                                   "fixed-step and the reference path (and for chains of 1..6 links), "
                                   "batch throughput, one robust pose per strategy with its dense-scan "
                                   "certificate; compiled vs numpy.")
    p.add_argument("--strategy", default="atr", help=f"strategy timed: {STRATEGY_HELP} [default: atr]")
    p.add_argument("--repeats", type=int, default=7, help="repeats for the medians [default: 7]")
    p.add_argument("--workers", type=int, default=None, help="processes for the throughput figure [default: all cores]")
    p.add_argument("--no-numpy-bound", action="store_true", help="skip the slow numpy bound (about a minute)")
    p.add_argument("--no-poses", action="store_true",
                   help="skip the robust pose per strategy at y_CoM = 0.76 m (seconds each, with its certificate)")
    p.add_argument("--pose-scan", type=int, default=100,
                   help="poses of each robust pose's dense-scan certificate; 0: none [default: 100]")
    p.add_argument("--no-scaling", action="store_true",
                   help="skip the bound pairs of chains of n = 1..6 links (their first run compiles each size)")
    p.add_argument("--viability", action="store_true",
                   help="also time one certified viability side at the Fig. 5 pose, cold and warm-started from "
                        "the 0.75 m pose (about a minute)")
    p.add_argument("--map", type=int, default=0, metavar="N",
                   help=f"also time an N x N survival map of LQR by each method (N = 200: about half a minute), "
                        f"at most {MAX_MAP_SIZE} [default: 0, none]")
    p.add_argument("--json", action="store_true", help="print one JSON object (progress goes to stderr)")
    p.set_defaults(func=cmd_bench)
