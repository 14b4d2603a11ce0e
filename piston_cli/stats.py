"""Statistics of a sweep directory, per parameter point (see piston_cli/sweep/ for the layout).

Per point: the number of completed runs; the fraction of runs that collapsed (any side) and the
fraction of the collapsed runs that collapsed on the left, each with its 95% Wilson score
interval; median and quartiles of the onset time (first |X - Lx/2| > F Lx/2), of the collapse
time and of the final piston position. Only completed runs enter the numbers; failed and
unfinished ones are counted apart.

The collapse and onset values stored in ``index.json`` use the default criteria (eta_collapse =
0.5, F = 0.2); other criteria are recomputed from the run files.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from piston_cli.analysis.collapse import Z95, quartiles, wilson_interval  # noqa: F401 (re-exported)
from piston_cli.errors import GranpistonError, OutputError

DEFAULT_ETA = 0.5
DEFAULT_ONSET = 0.2


def _key(params: Mapping[str, Any], keys: Sequence[str]) -> tuple:
    return tuple(_hashable(params.get(k)) for k in keys)


def _hashable(v):
    return tuple(_hashable(x) for x in v) if isinstance(v, list) else v


def point_stats(runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The statistics of the runs of one parameter point (entries as in index.json)."""
    done = [r for r in runs if r.get("status") == "completed"]
    n = len(done)
    left = sum(1 for r in done if r.get("collapse_side") == "left")
    right = sum(1 for r in done if r.get("collapse_side") == "right")
    collapsed = left + right
    return dict(
        runs=len(runs),
        completed=n,
        failed=sum(1 for r in runs if r.get("status") == "failed"),
        unfinished=sum(1 for r in runs if r.get("status") not in ("completed", "failed")),
        collapsed=collapsed,
        left=left,
        right=right,
        survived=n - collapsed,
        collapsed_fraction=(collapsed / n) if n else None,
        collapsed_ci95=_ci(collapsed, n),
        left_fraction=(left / collapsed) if collapsed else None,
        left_ci95=_ci(left, collapsed),
        onset_time=quartiles(r.get("onset_time") for r in done),
        collapse_time=quartiles(r.get("collapse_time") for r in done),
        X_final=quartiles(r.get("X_final") for r in done),
    )


def _ci(k, n):
    lo, hi = wilson_interval(k, n)
    return None if n == 0 else [lo, hi]


def recompute(out_dir: Path, runs: list[dict], *, onset_fraction: float, eta_collapse: float,
              wall_distance: float | None) -> list[dict]:
    """Collapse/onset of the completed runs with non-default criteria, from their files."""
    from piston_cli.sweep import analyse_file

    new = []
    for r in runs:
        r = dict(r)
        if r.get("status") == "completed":
            try:
                r.update(analyse_file(out_dir / r["file"], eta_collapse=eta_collapse,
                                      wall_distance=wall_distance, onset_fraction=onset_fraction))
            except GranpistonError as exc:
                r.update(status="failed", error=str(exc))
        new.append(r)
    return new


def sweep_stats(out_dir: str | Path, *, onset_fraction: float = DEFAULT_ONSET, eta_collapse: float = DEFAULT_ETA,
                wall_distance: float | None = None) -> dict[str, Any]:
    """Read DIR/index.json and return ``{"keys": [...], "points": [{"params": {...}, ...stats}]}``."""
    from piston_cli.sweep import read_index

    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise OutputError(f"{out_dir}: no such sweep directory")
    doc = read_index(out_dir)
    runs = list(doc.get("runs", []))
    default = onset_fraction == DEFAULT_ONSET and eta_collapse == DEFAULT_ETA and wall_distance is None
    if not default or any(r.get("status") == "completed" and "onset_time" not in r for r in runs):
        runs = recompute(out_dir, runs, onset_fraction=onset_fraction, eta_collapse=eta_collapse,
                         wall_distance=wall_distance)
    keys = list(doc.get("vary", {}))
    groups: dict[tuple, list[dict]] = {}
    params: dict[tuple, dict] = {}
    for r in runs:
        k = _key(r.get("params", {}), keys)
        groups.setdefault(k, []).append(r)
        params.setdefault(k, dict(r.get("params", {})))
    order = _point_order(doc, keys)
    ks = sorted(groups, key=lambda k: order.get(k, (len(order), str(k))))
    points = [dict(params=params[k], **point_stats(groups[k])) for k in ks]
    return dict(
        dir=str(out_dir),
        keys=keys,
        seeds=doc.get("seeds"),
        criteria=dict(onset_fraction=onset_fraction, eta_collapse=None if wall_distance is not None else eta_collapse,
                      wall_distance=wall_distance),
        points=points,
    )


def _point_order(doc, keys) -> dict[tuple, tuple]:
    """Points in the order of the --vary values (the product order)."""
    import itertools

    vals = [doc.get("vary", {}).get(k, []) for k in keys]
    return {tuple(_hashable(v) for v in combo): (i,) for i, combo in enumerate(itertools.product(*vals))}


# --------------------------------------------------------------------------------- output
def _g(v, fmt=".4g") -> str:
    return "-" if v is None else format(v, fmt)


def format_table(result: Mapping[str, Any]) -> str:
    keys = result["keys"]
    head = [*keys, "runs", "collapsed", "P(collapse) [95% CI]", "P(left|collapse) [95% CI]",
            "onset med [q1,q3]", "collapse t med [q1,q3]", "X_final med [q1,q3]"]
    rows = []
    for p in result["points"]:
        q = lambda d: "-" if d["median"] is None else f"{d['median']:.4g} [{d['q1']:.4g},{d['q3']:.4g}]"
        frac = lambda f, ci: "-" if f is None else f"{f:.3f} [{ci[0]:.3f},{ci[1]:.3f}]"
        runs = f"{p['completed']}" + (f" (+{p['failed']} failed)" if p["failed"] else "") + (
            f" (+{p['unfinished']} unfinished)" if p["unfinished"] else "")
        rows.append([*(str(p["params"].get(k)) for k in keys), runs, f"{p['collapsed']} (L{p['left']}/R{p['right']})",
                     frac(p["collapsed_fraction"], p["collapsed_ci95"]), frac(p["left_fraction"], p["left_ci95"]),
                     q(p["onset_time"]), q(p["collapse_time"]), q(p["X_final"])])
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(head)]
    line = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()
    c = result["criteria"]
    crit = (f"collapse: chamber length < {c['wall_distance']:g}" if c["wall_distance"] is not None
            else f"collapse: area fraction >= {c['eta_collapse']:g}")
    out = [f"sweep {result['dir']}: {len(result['points'])} point(s), {result.get('seeds')} seed(s) each; "
           f"{crit}; onset: |X - Lx/2| > {c['onset_fraction']:g} Lx/2", line(head)]
    out += [line(r) for r in rows]
    return "\n".join(out)


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) or v == "inf" for v in values)


def plot(result: Mapping[str, Any], path: str | Path) -> Path:
    """Fractions, times and final position against the first varied key (one line per value of
    the other keys); PDF or PNG by the file extension."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    if path.suffix.lower() not in (".pdf", ".png", ".svg"):
        raise OutputError(f"{path}: figure must end in .pdf, .png or .svg")
    keys = result["keys"]
    xkey = keys[0] if keys else None
    others = keys[1:]
    pts = result["points"]
    xs_all = [p["params"].get(xkey) for p in pts] if xkey else [0] * len(pts)
    numeric = bool(xkey) and _numeric(xs_all) and "inf" not in xs_all
    cats = [] if numeric else list(dict.fromkeys(map(str, xs_all)))
    series: dict[tuple, list[dict]] = {}
    for p in pts:
        series.setdefault(tuple(str(p["params"].get(k)) for k in others), []).append(p)

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True)
    for j, (label, ps) in enumerate(series.items()):
        xs = [p["params"].get(xkey) if numeric else cats.index(str(p["params"].get(xkey) if xkey else 0)) for p in ps]
        xs = np.asarray(xs, float)
        lab = ", ".join(f"{k}={v}" for k, v in zip(others, label)) or None
        color = f"C{j % 10}"
        for name, mk, ax in (("collapsed", "s", axes[0]), ("left", "o", axes[0])):
            f = [p[f"{name}_fraction"] for p in ps]
            ci = [p[f"{name}_ci95"] for p in ps]
            m = np.array([v is not None for v in f])
            if m.any():
                y = np.array([v for v in f if v is not None])
                lo = np.array([c[0] for c, ok in zip(ci, m) if ok])
                hi = np.array([c[1] for c, ok in zip(ci, m) if ok])
                ax.errorbar(xs[m], y, yerr=[y - lo, hi - y], fmt=mk + ("-" if name == "left" else "--"), color=color,
                            capsize=3, mfc="none" if name == "collapsed" else color,
                            label=f"{'P(left | collapse)' if name == 'left' else 'P(collapse)'}" + (f" {lab}" if lab else ""))
        for name, mk, ls in (("onset_time", "^", "--"), ("collapse_time", "v", "-")):
            _qplot(axes[1], xs, [p[name] for p in ps], mk, ls, color, name.replace("_", " ") + (f" {lab}" if lab else ""))
        _qplot(axes[2], xs, [p["X_final"] for p in ps], "o", "-", color, lab)
    axes[0].set_ylim(-0.03, 1.03)
    axes[0].axhline(0.5, color="0.7", lw=0.8, zorder=0)
    axes[0].set_ylabel("fraction (95% Wilson CI)")
    axes[1].set_ylabel("time (median, quartiles)")
    axes[2].set_ylabel("final piston position X (median, quartiles)")
    for ax in axes:
        if xkey:
            ax.set_xlabel(xkey)
        if numeric and len(xs_all) and min(xs_all) > 0 and max(xs_all) / min(xs_all) >= 20:
            ax.set_xscale("log")
        if not numeric:
            ax.set_xticks(range(len(cats)), cats)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    if any(p["onset_time"]["n"] or p["collapse_time"]["n"] for p in pts):
        axes[1].set_yscale("log")
    fig.suptitle(f"{result['dir']}", fontsize=8)
    try:
        fig.savefig(path)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write figure ({exc.strerror or exc})") from None
    finally:
        plt.close(fig)
    return path


def _qplot(ax, xs, qs, marker, ls, color, label):
    m = np.array([q["median"] is not None for q in qs], bool)
    if not m.any():
        return
    med = np.array([q["median"] for q in qs if q["median"] is not None])
    lo = np.array([q["q1"] for q in qs if q["median"] is not None])
    hi = np.array([q["q3"] for q in qs if q["median"] is not None])
    ax.errorbar(xs[m], med, yerr=[med - lo, hi - med], fmt=marker + ls, color=color, capsize=3, label=label)


def profile_means(sweep_dir, out_dir) -> list[tuple[dict, Path, int]]:
    """One ensemble-mean file per parameter point of a sweep (its completed runs with
    profiles): [(params, file, runs)]. Files are out_dir/point<k>.h5, k in the points' order."""
    from piston_cli.analysis.profiles import ensemble_mean, read_profiles, write_mean
    from piston_cli.sampling import sample_times
    from piston_cli.sweep import read_index

    sweep_dir, out_dir = Path(sweep_dir), Path(out_dir)
    doc = read_index(sweep_dir)
    keys = list(doc.get("vary", {}))
    groups: dict[tuple, list[dict]] = {}
    for r in doc.get("runs", []):
        if r.get("status") == "completed":
            groups.setdefault(_key(r.get("params", {}), keys), []).append(r)
    written = []
    for k, (key, entries) in enumerate(groups.items()):
        runs = [read_profiles(sweep_dir / e["file"]) for e in entries]
        cfg = runs[0].cfg
        grid = sample_times(cfg.record, cfg.t_end)
        mean = ensemble_mean(runs, grid)
        path = write_mean(out_dir / f"point{k}.h5", mean, cfg, [e["file"] for e in entries])
        written.append((dict(entries[0].get("params", {})), path, len(runs)))
    if not written:
        raise GranpistonError(f"{sweep_dir}: no completed runs to average")
    return written
