"""A study's report: ``report.md`` and its figures, from the table of runs.

- grid: the RMS errors against one varied name (lines) or as heatmaps over two, and the
  exponents of a power law fitted to each error over every positive varied name;
- monte_carlo: the empirical distribution (ECDF) of every error per controller, its
  quantiles and the probability of staying under the spec's thresholds (with a 95 % Wilson
  interval), and the rank correlation of each varied name with each error;
- sobol: first- and total-order Sobol' indices with 95 % confidence intervals (SALib);
- list: the table of runs (with real drives: their peaks, and a figure of them).

Every report ends with the throughput of the invocation that computed the runs and how a
10,000-run study of the same runs would be sized on a cluster.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import io
from .engine import Throughput
from .names import salib
from .spec import DOFS, StudySpec, fault_label

UNITS = {"x": ("µm", 1e6), "y": ("µm", 1e6), "z": ("µm", 1e6), "alpha": ("µrad", 1e6),
         "beta": ("µrad", 1e6), "gamma": ("µrad", 1e6)}
SYMBOL = {"x": "x", "y": "y", "z": "z", "alpha": "α", "beta": "β", "gamma": "γ"}
SOBOL_RESAMPLES = 1000  # bootstrap resamples of a Sobol' index's interval
COLORS = {"ctc": "tab:red", "robust": "tab:blue"}
#: units of the names a study varies, for axes
NAME_UNITS = {"disturbance_amplitude": "× the paper's", "disturbance_frequency": "rad/s",
              "control_rate": "Hz", "duration": "s", "dt": "s", "d": "m", "theta": "rad",
              "omega": "rad/s", "tolerance": "m, rad", "plant.hinge_error": "m",
              "plant.mantle_com_offset": "m", "plant.mantle_mass": "kg",
              "plant.mantle_com_height": "m", "plant.cylinder_mass": "kg", "plant.rod_mass": "kg",
              "plant.cylinder_com": "m", "plant.rod_com": "m", "plant.gravity": "m/s²",
              "material_scale": "× the calibrated bed", "encoder_resolution": "m",
              "encoder_noise": "m", "control_delay": "samples", "actuator_bandwidth": "Hz",
              "observer_bandwidth": "rad/s", "tolerance_factor": "-"}
AGREE = 0.10  # "matches the default": every RMS error within 10 % of the default point's


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _fmt(v: float, digits: int = 3) -> str:
    if v is None or not np.isfinite(v):
        return "–"
    return f"{v:.{digits}g}"


def _scaled(dof: str, v: float) -> str:
    return _fmt(UNITS[dof][1] * v)


def _label(output: str) -> str:
    """'rms_alpha' -> 'α rms', 'peak_force' -> 'peak force'."""
    kind, _, dof = output.partition("_")
    return f"{SYMBOL[dof]} {kind}" if dof in SYMBOL else output.replace("_", " ")


def _value(v) -> str:
    """A varied name's value in a table: 'default' for an unset one."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "default"
    return f"{v:g}" if isinstance(v, float) else str(v)


def write(out: Path, spec: StudySpec, frame, tp: Throughput, reused_now: bool = False
          ) -> list[Path]:
    """Write ``report.md`` and the figures of ``spec``'s kind into ``out``; return the paths.
    ``tp`` is the throughput of the invocation that computed the runs; ``reused_now`` says the
    present one found them all stored."""
    ok = frame[frame["status"] == "ok"]
    failed = frame[frame["status"] != "ok"]
    lines = [f"# Study `{spec.name}`", ""]
    if spec.description:
        lines += [spec.description.strip(), ""]
    settings = ", ".join(f"{k} = {v!r}" for k, v in spec.fixed.items()) or "defaults"
    lines += [f"Kind **{spec.kind}** from `{spec.source}`; controllers "
              f"{', '.join(spec.arms)}; fixed settings: {settings}. "
              f"{len(frame)} runs: {len(ok)} ok, {len(failed)} failed. Errors are RMS (time-"
              f"weighted) and max of X − X_d over t ≥ {spec.t_from:g} s; x, y, z in µm, α, β, γ "
              f"in µrad. Every row is in `runs.parquet`.", ""]
    if spec.vary:
        lines += ["Varied:", ""] + [f"- `{n}`: " + (
            ", ".join(f"{x:g}" if isinstance(x, float) else fault_label(x)
                      if isinstance(x, dict) else str(x) for x in v.values)
            if v.values is not None else f"{v.distribution}{list(v.parameters)}")
            for n, v in spec.vary.items()] + [""]
    if len(failed):
        lines += [f"## Failed runs ({len(failed)})", ""]
        for _, r in failed.head(10).iterrows():
            lines.append(f"- `{r['run_id']}` ({r['controller']}, {_point(spec, r)}): "
                         f"{r['message']}")
        if len(failed) > 10:
            lines.append(f"- … and {len(failed) - 10} more (see `runs.parquet`)")
        lines.append("")
    paths: list[Path] = []
    if len(ok):
        kind = {"grid": _grid, "monte_carlo": _monte_carlo, "sobol": _sobol,
                "list": _listing}[spec.kind]
        more, figs = kind(out, spec, frame, ok)
        lines += more
        paths += figs
    lines += _throughput(frame, tp, reused_now)
    paths.insert(0, io.write_text(out / "report.md", "\n".join(lines) + "\n"))
    return paths


def _point(spec: StudySpec, r) -> str:
    return ", ".join(f"{n} = {r[n]:.4g}" if isinstance(r[n], float) else f"{n} = {r[n]}"
                     for n in spec.vary) or (r.get("label") or "fixed settings")


# -- grid ------------------------------------------------------------------------------------
def _numeric(frame, name: str) -> bool:
    import pandas as pd

    return pd.api.types.is_numeric_dtype(frame[name])


def _grid(out: Path, spec: StudySpec, frame, ok) -> tuple[list[str], list[Path]]:
    names = [n for n in spec.vary if _numeric(frame, n)]
    lines = ["## Errors at every point", "",
             "| controller | " + " | ".join(f"`{n}`" for n in spec.vary) + " | "
             + " | ".join(f"{SYMBOL[d]} rms" for d in DOFS) + " | peak force [N] |",
             "|---|" + "---|" * (len(spec.vary) + len(DOFS) + 1)]
    for _, r in frame.iterrows():
        vals = " | ".join(_value(r[n]) for n in spec.vary)
        errs = " | ".join(_scaled(d, r[f"rms_{d}"]) for d in DOFS)
        lines.append(f"| {r['controller']} | {vals} | {errs} | {_fmt(r['peak_force'], 4)} |")
    lines.append("")
    if spec.thresholds and names:
        lines += _grid_thresholds(spec, frame, names)
    figs = []
    fit = ok.dropna(subset=names)  # "default" points are not on the power law
    positive = [n for n in names if (fit[n] > 0).all() and fit[n].nunique() > 1]
    if positive:
        lines += ["## Power-law reading", "",
                  "Exponents b of a least-squares fit log rms = c + Σ b·log(value) over the "
                  "grid, per controller: an error that follows a name has b near 1 (or its "
                  "own power), one that ignores it b near 0.", "",
                  "| controller | error | " + " | ".join(f"b(`{n}`)" for n in positive)
                  + " | fit residual (log) |", "|---|---|" + "---|" * (len(positive) + 1)]
        for c in spec.arms:
            for d in DOFS:
                got = power_law(fit, positive, c, f"rms_{d}")
                if got is None:
                    continue
                b, res = got
                lines.append(f"| {c} | {SYMBOL[d]} | " + " | ".join(f"{x:+.2f}" for x in b)
                             + f" | {res:.2f} |")
        lines.append("")
    if len(names) == 1:
        if ok[names[0]].isna().any():
            lines += _against_default(spec, ok, names[0])
        figs.append(_grid_lines(out, spec, ok, names[0]))
    elif len(names) >= 2:
        figs.append(_grid_heatmaps(out, spec, ok, names[0], names[1], frame))
        if len(names) > 2:
            lines += [f"The heatmaps show `{names[0]}` × `{names[1]}` at the first value of "
                      f"the other names; the table above has every point.", ""]
    if figs:
        lines += [f"![{f.stem}]({f.name})" for f in figs] + [""]
    return lines, figs


def _grid_thresholds(spec: StudySpec, frame, names: list) -> list[str]:
    """Where each controller keeps every thresholded RMS error: per controller (and value of
    the grid's text-valued names), the lowest value of the first numeric name and the largest
    of the second at which some point passes, and a pass table over the two."""
    thr = spec.thresholds
    text = [n for n in spec.vary if n not in names]
    a, b = names[0], names[1] if len(names) > 1 else None
    said = ", ".join(f"{SYMBOL[d]} ≤ {_scaled(d, v)} {UNITS[d][0]}" for d, v in thr.items())
    source = f" (source: {spec.thresholds_source})" if spec.thresholds_source else ""
    passed = np.ones(len(frame), dtype=bool)
    for d, v in thr.items():
        passed &= (frame["status"] == "ok").to_numpy() & (frame[f"rms_{d}"] <= v).to_numpy()
    frame = frame.assign(_pass=passed)
    lines = ["## Where the thresholds hold", "",
             f"A point passes when every RMS error over t ≥ {spec.t_from:g} s is within the "
             f"spec's thresholds: {said}{source}. A failed run does not pass.", "",
             "| controller | " + "".join(f"`{n}` | " for n in text) + f"lowest `{a}` | "
             + (f"largest `{b}` | " if b else "") + "peak force there [N] |",
             "|---|" + "---|" * (len(text) + (3 if b else 2))]
    groups = frame.groupby(["controller", *text], sort=False)
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        p = g[g["_pass"]]
        head = f"| {key[0]} | " + "".join(f"{k} | " for k in key[1:])
        if not len(p):
            lines.append(head + "none passes | " + ("– | " if b else "") + "– |")
            continue
        low = p.loc[p[a].idxmin()]
        cell = f"{low[a]:g}" + (f" (at `{b}` = {low[b]:g})" if b else "")
        if b:
            wide = p.loc[p[b].idxmax()]
            cell += f" | {wide[b]:g} (at `{a}` = {wide[a]:g})"
        lines.append(head + cell + f" | {_fmt(low['peak_force'], 4)} |")
    lines.append("")
    if b:
        lines += [f"Pass table (✓: passes, with its peak force [N]; ✗: over a threshold; "
                  f"fail: the run failed), rows `{b}`, columns `{a}`:", ""]
        cols = sorted(frame[a].dropna().unique())
        for key, g in groups:
            key = key if isinstance(key, tuple) else (key,)
            lines += [f"**{' / '.join(str(k) for k in key)}**", "",
                      f"| `{b}` \\ `{a}` | " + " | ".join(f"{c:g}" for c in cols) + " |",
                      "|---|" + "---|" * len(cols)]
            for rv in sorted(g[b].dropna().unique()):
                cells = []
                for c in cols:
                    r = g[(g[a] == c) & (g[b] == rv)]
                    if not len(r):
                        cells.append("")
                        continue
                    r = r.iloc[0]
                    cells.append("fail" if r["status"] != "ok" else
                                 f"✓ {_fmt(r['peak_force'], 3)}" if r["_pass"] else "✗")
                lines.append(f"| {rv:g} | " + " | ".join(cells) + " |")
            lines.append("")
    return lines


def power_law(ok, names: list, controller: str, column: str):
    """Exponents b (one per name) and the RMS log residual of the least-squares fit
    log y = c + Σ b·log(name) over one controller's ok rows; None if it cannot be fitted."""
    sub = ok[ok["controller"] == controller].dropna(subset=names)
    y = np.log(sub[column].to_numpy(float)) if len(sub) else np.array([])
    if len(sub) <= len(names) or not np.all(np.isfinite(y)):
        return None
    A = np.column_stack([np.log(sub[n].to_numpy(float)) for n in names] + [np.ones(len(sub))])
    b, *_ = np.linalg.lstsq(A, y, rcond=None)
    return b[:-1], float(np.sqrt(np.mean((A @ b - y) ** 2)))


def default_agreement(ok, name: str, controller: str):
    """[(value, largest relative RMS difference from the default point, peak-force ratio)]
    sorted by value, and the smallest value from which every larger one is within
    :data:`AGREE` (None if none is); None when the controller has no default point."""
    sub = ok[ok["controller"] == controller]
    ref = sub[sub[name].isna()]
    if ref.empty:
        return None
    ref = ref.iloc[0]
    rows = []
    for _, r in sub[sub[name].notna()].sort_values(name).iterrows():
        dev = max(abs(r[f"rms_{d}"] / ref[f"rms_{d}"] - 1) for d in DOFS)
        rows.append((float(r[name]), float(dev), float(r["peak_force"] / ref["peak_force"])))
    k = len(rows)
    while k > 0 and rows[k - 1][1] <= AGREE:
        k -= 1
    return rows, (rows[k][0] if k < len(rows) else None)


def _axis(name: str) -> str:
    unit = NAME_UNITS.get(name, "-" if "factor" in name else None)
    return f"{name} [{unit}]" if unit else name


def _against_default(spec: StudySpec, ok, name: str) -> list[str]:
    """For a one-name grid with a ``default`` point: how far each value is from it."""
    lines = [f"## Against `{name}` at its default", "",
             "Largest relative difference of the six RMS errors from the default point's, and "
             "the peak force over the default's.", "",
             "| controller | " + f"`{name}` | largest relative RMS difference | peak force / "
             "default's |", "|---|---|---|---|"]
    reading = []
    for c in spec.arms:
        got = default_agreement(ok, name, c)
        if got is None:
            continue
        rows, first = got
        lines += [f"| {c} | {v:g} | {dev:.3g} | {force:.3g} |" for v, dev, force in rows]
        reading.append(f"{c.upper()}: " + (
            f"within {100 * AGREE:.0f} % of the default from `{name}` = {first:g} on"
            if first is not None else f"not within {100 * AGREE:.0f} % of the default at any "
                                      f"value"))
    return lines + ["", "; ".join(reading) + ".", ""]


def _grid_lines(out: Path, spec: StudySpec, ok, name: str) -> Path:
    """Each RMS error and the peak force against one varied name, per controller; a point at
    the setting's default is a dashed horizontal line."""
    plt = _plt()
    fig, axes = plt.subplots(2, 4, figsize=(15, 6.5), sharex=True)
    panels = [(f"rms_{d}", f"{SYMBOL[d]} RMS [{UNITS[d][0]}]", UNITS[d][1]) for d in DOFS]
    panels.append(("peak_force", "peak actuator force [N]", 1.0))
    for ax, (col, title, k) in zip(axes.ravel(), panels):
        for c in spec.arms:
            sub = ok[ok["controller"] == c].sort_values(name)
            on = sub[sub[name].notna()]
            ax.plot(on[name], k * on[col], "o-", color=COLORS.get(c), label=c.upper())
            for v in sub.loc[sub[name].isna(), col]:
                ax.axhline(k * v, color=COLORS.get(c), ls="--", lw=1,
                           label=f"{c.upper()}, {name} at its default")
        ax.set(yscale="log", title=title)
        if (ok[name].dropna() > 0).all():
            ax.set_xscale("log")
        _plain_log_ticks(ax)
        ax.grid(alpha=0.3, which="both")
    axes[-1, -1].axis("off")
    for ax in axes[-1, :-1]:
        ax.set_xlabel(_axis(name))
    axes[0, 3].set_xlabel(_axis(name))
    axes[0, 3].xaxis.set_tick_params(labelbottom=True)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    axes[-1, -1].legend(handles, labels, loc="center")
    fig.suptitle(f"{spec.name}: RMS tracking error against {name}")
    fig.tight_layout()
    path = io.savefig(fig, out / "grid_lines.png", dpi=110)
    plt.close(fig)
    return path


def _plain_log_ticks(ax) -> None:
    """Log axes without minor tick labels (on spans under a decade and a half matplotlib
    labels them, and they overlap) and with major ones in plain numbers."""
    from matplotlib.ticker import NullFormatter

    for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
        if scale == "log":
            axis.set_minor_formatter(NullFormatter())


def _cell(value: float) -> str:
    """A heatmap cell's value in at most four or five characters: 3 significant digits from 1
    to 999, 2 below 1, thousands as k (25k, 1.2k)."""
    if value >= 1e4:
        return f"{value / 1e3:.0f}k"
    if value >= 1e3:
        return f"{value / 1e3:.1f}k"
    return f"{value:.3g}" if value >= 1 else f"{value:.2g}"


def _grid_heatmaps(out: Path, spec: StudySpec, ok, a: str, b: str, frame_all=None) -> Path:
    """RMS errors over two varied names, a panel per controller and coordinate; a failed run
    is marked in its cell."""
    from matplotlib.colors import LogNorm

    plt = _plt()
    others = [n for n in spec.vary if n not in (a, b)]
    sel = ok.dropna(subset=[a, b])
    for n in others:
        first = spec.vary[n].values[0]
        if isinstance(first, dict):  # a fault's table: the table shows its label
            first = fault_label(first)
        sel = sel[sel[n].isna()] if first == "default" else sel[sel[n] == first]
    xs, ys = sorted(sel[b].unique()), sorted(sel[a].unique())
    lost = frame_all[frame_all["status"] != "ok"] if frame_all is not None else ok.iloc[:0]
    rows = len(spec.arms)
    fig, axes = plt.subplots(rows, 6, figsize=(17, 2.9 * rows + 0.6), squeeze=False)
    for i, c in enumerate(spec.arms):
        sub = sel[sel["controller"] == c]
        for j, d in enumerate(DOFS):
            unit, k = UNITS[d]
            grid = np.full((len(ys), len(xs)), np.nan)
            for _, r in sub.iterrows():
                grid[ys.index(r[a]), xs.index(r[b])] = k * r[f"rms_{d}"]
            failed = {(ys.index(r[a]), xs.index(r[b])) for _, r in
                      lost[lost["controller"] == c].iterrows()
                      if r[a] in ys and r[b] in xs}
            ax = axes[i, j]
            finite = grid[np.isfinite(grid) & (grid > 0)]
            norm = LogNorm(finite.min(), finite.max()) if finite.size and finite.min() < \
                finite.max() else None
            im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", norm=norm)
            for (u, v), val in np.ndenumerate(grid):
                if np.isfinite(val):
                    dark = norm is None or val < math.sqrt(norm.vmin * norm.vmax)
                    ax.text(v, u, _cell(val), ha="center", va="center", fontsize=7,
                            color="w" if dark else "k")
                elif (u, v) in failed:
                    ax.text(v, u, "×\nfailed", ha="center", va="center", fontsize=6,
                            color="crimson")
            ax.set_xticks(range(len(xs)), [f"{x:.3g}" for x in xs], fontsize=7,
                          rotation=45 if len(xs) > 4 else 0)
            ax.set_yticks(range(len(ys)), [f"{y:.3g}" for y in ys], fontsize=8)
            ax.set_title(f"{c.upper()}: {SYMBOL[d]} RMS [{unit}]", fontsize=9)
            if i == rows - 1:
                ax.set_xlabel(_axis(b), fontsize=8)
            if j == 0:
                ax.set_ylabel(_axis(a), fontsize=8)
            bar = fig.colorbar(im, ax=ax, fraction=0.046, pad=0.03)
            _plain_log_ticks(bar.ax)  # a colour bar spanning less than a decade: no clutter
    fig.suptitle(f"{spec.name}: RMS tracking error over {a} × {b}")
    fig.tight_layout()
    path = io.savefig(fig, out / "grid_heatmap.png", dpi=100)
    plt.close(fig)
    return path


# -- Monte Carlo -------------------------------------------------------------------------------
def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k / n."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def _monte_carlo(out: Path, spec: StudySpec, frame, ok) -> tuple[list[str], list[Path]]:
    lines = ["## Distribution of the errors", "",
             f"{spec.samples} samples of the varied names (seed {spec.seed}), each run with "
             "every controller. A failed run counts as over every threshold.", "",
             "| controller | error | median | 90 % | 99 % | max | threshold | P(≤ threshold) "
             "[95 % CI] |", "|---|---|---|---|---|---|---|---|"]
    for c in spec.arms:
        allc = frame[frame["controller"] == c]
        sub = ok[ok["controller"] == c]
        for d in DOFS:
            v = sub[f"rms_{d}"].to_numpy(float)
            q = np.quantile(v, [0.5, 0.9, 0.99]) if v.size else [np.nan] * 3
            thr = spec.thresholds.get(d)
            if thr is None:
                p_text, t_text = "–", "–"
            else:
                k, n = int(np.sum(v <= thr)), len(allc)
                lo, hi = wilson(k, n)
                p_text = f"{k / n:.3f} [{lo:.3f}, {hi:.3f}]"
                t_text = _scaled(d, thr)
            lines.append(f"| {c} | {SYMBOL[d]} rms | " + " | ".join(_scaled(d, x) for x in q)
                         + f" | {_scaled(d, v.max() if v.size else np.nan)} | {t_text} | "
                           f"{p_text} |")
    lines.append("")
    names = [n for n in spec.vary if ok[n].nunique() > 1]
    if names:
        lines += ["## What moves the errors", "",
                  "Two Spearman rank correlations of each varied name x with each RMS error: "
                  "ρ(x), which sees an error that grows or falls with x, and ρ(|x − median x|), "
                  "which sees one that grows away from the middle of x's range either way (a "
                  "V-shaped effect, which ρ(x) reads as none). |ρ| near 1: the name orders the "
                  "error; both near 0: it does not, as far as ranks can tell (the Sobol' "
                  "study gives variance shares).", "",
                  "| controller | name | " + " | ".join(
                      f"{SYMBOL[d]}: ρ(x), ρ(abs(x − med))" for d in DOFS) + " |",
                  "|---|---|" + "---|" * len(DOFS)]
        for c in spec.arms:
            sub = ok[ok["controller"] == c]
            errors = [f"rms_{d}" for d in DOFS]
            corr = sub[names + errors].rank().corr()
            away = sub[names].sub(sub[names].median()).abs()
            corr_away = away.join(sub[errors]).rank().corr()
            for n in names:
                lines.append(f"| {c} | `{n}` | " + " | ".join(
                    f"{corr.loc[n, e]:+.2f}, {corr_away.loc[n, e]:+.2f}" for e in errors)
                    + " |")
        lines.append("")
    fig = _ecdf(out, spec, frame, ok)
    lines += [f"![ECDF]({fig.name})", ""]
    return lines, [fig]


def _ecdf(out: Path, spec: StudySpec, frame, ok) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(12, 7.6))
    for ax, d in zip(axes.ravel(), DOFS):
        unit, k = UNITS[d]
        thr = spec.thresholds.get(d)
        for c in spec.arms:
            n = int((frame["controller"] == c).sum())
            v = np.sort(k * ok.loc[ok["controller"] == c, f"rms_{d}"].to_numpy(float))
            if not v.size:
                continue
            label = c.upper()
            if thr is not None:
                label += f": P(≤ {k * thr:.3g}) = {np.sum(v <= k * thr) / n:.2f}"
            ax.step(v, np.arange(1, v.size + 1) / n, where="post", color=COLORS.get(c),
                    label=label)
        if thr is not None:
            ax.axvline(k * thr, color="k", ls="--", lw=0.8)
        ax.set(xscale="log", ylim=(0, 1.02), xlabel=f"{SYMBOL[d]} RMS [{unit}]",
               ylabel="fraction of runs ≤")
        _plain_log_ticks(ax)
        ax.grid(alpha=0.3, which="both")
        if any(line.get_label() and not line.get_label().startswith("_")
               for line in ax.get_lines()):
            ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(0.0, -0.28),
                      frameon=False, ncol=1)  # below the panel: it covers no curve
    fig.suptitle(f"{spec.name}: ECDF of the RMS tracking errors ({spec.samples} samples)")
    fig.tight_layout(h_pad=3.0)
    path = io.savefig(fig, out / "ecdf.png", dpi=110)
    plt.close(fig)
    return path


# -- Sobol ------------------------------------------------------------------------------------
def sobol_indices(spec: StudySpec, frame, controller: str, output: str) -> dict:
    """SALib's Sobol' indices (S1, ST per name) of one output of one controller, with 95 %
    bootstrap-percentile intervals clipped to [0, 1] (S1_low, S1_high, ST_low, ST_high);
    the rows must be in the spec's sample order and all ok."""
    sobol = salib("analyze.sobol")
    sub = frame[frame["controller"] == controller]
    y = sub[output].to_numpy(float)
    res = sobol.analyze(spec.problem(), y, calc_second_order=False, conf_level=0.95,
                        seed=spec.seed)
    out = {k: np.asarray(res[k]) for k in ("S1", "ST")}
    # 95 % intervals: percentiles of SOBOL_RESAMPLES bootstrap resamples of the base
    # samples, clipped to [0, 1] where the indices live (SALib's own are normal ±)
    D = len(spec.vary)
    A, B, AB, _ = sobol.separate_output_values(y, D, spec.samples, False)
    rng = np.random.default_rng(spec.seed)
    s1, st = np.empty((SOBOL_RESAMPLES, D)), np.empty((SOBOL_RESAMPLES, D))
    for k in range(SOBOL_RESAMPLES):
        i = rng.integers(spec.samples, size=spec.samples)
        for j in range(D):
            s1[k, j] = sobol.first_order(A[i], AB[i, j], B[i])
            st[k, j] = sobol.total_order(A[i], AB[i, j], B[i])
    for key, boot in (("S1", s1), ("ST", st)):
        lo, hi = np.clip(np.percentile(boot, [2.5, 97.5], axis=0), 0.0, 1.0)
        out[f"{key}_low"], out[f"{key}_high"] = lo, hi
    return out


def _sobol(out: Path, spec: StudySpec, frame, ok) -> tuple[list[str], list[Path]]:
    names = list(spec.vary)
    outputs = list(spec.outputs)
    n_points = spec.samples * (len(names) + 2)
    lines = ["## Sobol' sensitivity", "",
             f"Saltelli/Sobol' design of SALib, base sample N = {spec.samples}, "
             f"{len(names)} names: {n_points} points per controller. S1 is the share of an "
             "error's variance a name explains alone, ST with all its interactions; the "
             f"brackets are 95 % intervals, the percentiles of {SOBOL_RESAMPLES} bootstrap "
             "resamples of the base sample, clipped to [0, 1].", ""]
    results = {}
    for c in spec.arms:
        sub = frame[frame["controller"] == c]
        if len(sub) != n_points or (sub["status"] != "ok").any():
            lines += [f"{c}: {int((sub['status'] != 'ok').sum())} of {n_points} runs failed or "
                      "are missing; Sobol' indices need every run, so none are given.", ""]
            continue
        lines += [f"### {c.upper()}", "", "| error | " + " | ".join(
            f"`{n}` S1 | `{n}` ST" for n in names) + " |", "|---|" + "---|---|" * len(names)]
        for o in outputs:
            s = sobol_indices(spec, frame, c, o)
            results[(c, o)] = s
            lines.append(f"| {_label(o)} | " + " | ".join(
                f"{s['S1'][i]:.2f} [{s['S1_low'][i]:.2f}, {s['S1_high'][i]:.2f}] | "
                f"{s['ST'][i]:.2f} [{s['ST_low'][i]:.2f}, {s['ST_high'][i]:.2f}]"
                for i in range(len(names))) + " |")
        lines.append("")
        top = {o: names[int(np.argmax(results[(c, o)]["ST"]))] for o in outputs}
        lines += ["Largest total-order index: " + ", ".join(
            f"{_label(o)} → `{n}`" for o, n in top.items()) + ".", ""]
    figs = []
    if results:
        figs.append(_sobol_figure(out, spec, results, names, outputs))
        lines += [f"![Sobol]({figs[0].name})", ""]
    return lines, figs


def _sobol_figure(out: Path, spec: StudySpec, results: dict, names: list, outputs: list) -> Path:
    plt = _plt()
    controllers = sorted({c for c, _ in results}, key=list(spec.arms).index)
    fig, axes = plt.subplots(len(controllers), len(outputs),
                             figsize=(2.6 * len(outputs) + 1, 3.2 * len(controllers) + 0.8),
                             squeeze=False, sharey=True)
    x = np.arange(len(names))
    for i, c in enumerate(controllers):
        for j, o in enumerate(outputs):
            ax = axes[i, j]
            s = results[(c, o)]
            for dx, key, label in ((-0.2, "S1", "S1 (first order)"), (0.2, "ST", "ST (total)")):
                err = np.abs(np.vstack([s[key] - s[f"{key}_low"], s[f"{key}_high"] - s[key]]))
                ax.bar(x + dx, s[key], 0.4, yerr=err, capsize=2, label=label)
            ax.set_xticks(x, [n.replace("plant.", "") for n in names], rotation=60,
                          ha="right", fontsize=7)
            ax.set_title(f"{c.upper()}: {_label(o)}", fontsize=9)
            ax.axhline(0, color="k", lw=0.5)
            ax.set_ylim(-0.05, 1.05)
            ax.grid(alpha=0.3, axis="y")
    axes[0, 0].legend(fontsize=7)
    for ax in axes[:, 0]:
        ax.set_ylabel("Sobol' index")
    fig.suptitle(f"{spec.name}: Sobol' indices with 95 % confidence intervals "
                 f"(N = {spec.samples})")
    fig.tight_layout()
    path = io.savefig(fig, out / "sobol.png", dpi=110)
    plt.close(fig)
    return path


# -- list -------------------------------------------------------------------------------------
def _listing(out: Path, spec: StudySpec, frame, ok) -> tuple[list[str], list[Path]]:
    drives = _drive_columns(frame)
    lines = ["## Runs", "", "| run | controller | scenario | " + " | ".join(
        f"{SYMBOL[d]} rms" for d in DOFS) + " | peak force [N] | "
        + "".join(f"{DRIVE_HEADS[k]} | " for k in drives) + "loop drift [m] | wall [s] |",
        "|---|---|---|" + "---|" * (len(DOFS) + 3 + len(drives))]
    for _, r in frame.iterrows():
        lines.append(f"| {r['label']} | {r['controller']} | {r['scenario']} | " + " | ".join(
            _scaled(d, r[f"rms_{d}"]) for d in DOFS) + f" | {_fmt(r['peak_force'], 4)} | "
            + "".join(f"{_fmt(DRIVE_SCALE[k] * r[k], 3)} | " for k in drives)
            + f"{_fmt(r['loop_drift'], 2)} | {_fmt(r['wall_time'], 3)} |")
    figs = [_drive_figure(out, spec, ok, drives)] if drives and len(ok) else []
    return lines + [""] + ([f"![runs on real drives]({figs[0].name})", ""] if figs else []), figs


#: a list's columns of real-drive figures, as the table heads them and their scale from SI
DRIVE_HEADS = {"pressure_min": "lowest pressure [bar]", "pressure_max": "highest pressure [bar]",
               "spool_peak": "spool peak", "current_peak": "current peak [A]"}
DRIVE_SCALE = {"pressure_min": 1e-5, "pressure_max": 1e-5, "spool_peak": 1.0,
               "current_peak": 1.0}


def _drive_columns(frame) -> list[str]:
    """The real-drive columns a study's rows have values in (none: no run had a drive)."""
    return [k for k in DRIVE_HEADS if k in frame and frame[k].notna().any()]


def _drive_figure(out: Path, spec: StudySpec, ok, drives: list[str]) -> Path:
    """``drives.png``: each run's position and tilt RMS (log) and, beside them, its drive's
    peaks (pressure in bar, spool, current in A)."""
    plt = _plt()
    labels = list(ok["label"])
    y = np.arange(len(labels))
    fig, axes = plt.subplots(1, 2, figsize=(11, 0.32 * len(labels) + 1.6), sharey=True)
    ax = axes[0]
    for k, (d, unit) in enumerate((("x", 1e6), ("alpha", 1e6))):
        ax.barh(y + (k - 0.5) * 0.38, np.maximum(unit * ok[f"rms_{d}"].to_numpy(), 1e-3),
                height=0.38, label=f"{SYMBOL[d]} RMS [{'µm' if d == 'x' else 'µrad'}]")
    ax.set_xscale("log")
    ax.set_yticks(y, labels, fontsize=7)
    ax.invert_yaxis()
    ax.axvline(5, color="k", lw=0.6, ls=":")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, axis="x", which="both")
    ax = axes[1]
    for k, name in enumerate(drives):
        ax.barh(y + (k - (len(drives) - 1) / 2) * 0.8 / len(drives),
                DRIVE_SCALE[name] * ok[name].to_numpy(), height=0.8 / len(drives),
                label=DRIVE_HEADS[name])
    ax.set_xscale("symlog", linthresh=1.0)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, axis="x")
    fig.suptitle(f"{spec.name} on real drives: accuracy (dotted: 5 µm / "
                 "5 µrad) and the drives' peaks", fontsize=9)
    fig.tight_layout()
    path = io.savefig(fig, out / "drives.png", dpi=110)
    plt.close(fig)
    return path


# -- throughput ---------------------------------------------------------------------------------
def _throughput(frame, tp: Throughput, reused_now: bool) -> list[str]:
    lines = ["## Throughput", ""]
    b = tp.breakdown()
    if reused_now:
        lines.append("The last invocation found every run stored and computed none; the "
                     "numbers below are those of the invocation that computed them "
                     "(`study.json`).\n")
    if tp.computed:
        lines.append(
            f"{'That' if reused_now else 'This'} invocation computed {tp.computed} runs "
            f"({tp.reused} were already stored"
            + (f"; {tp.stale} stored by other code or settings were not reused" if tp.stale
               else "") + ") on "
            f"{tp.workers} worker(s) in {tp.wall:.1f} s after {tp.startup:.1f} s of start-up: "
            f"**{tp.runs_per_second:.3g} runs/s, {tp.speed:.3g} simulated seconds per wall "
            f"second**. The workers simulated for {tp.compute:.1f} s; on top of that, as "
            f"fractions of it: {100 * b['gaps']:.1f} % between runs (scheduling, "
            f"serialisation, results), {100 * b['build']:.1f} % building plants, "
            f"{100 * b['task_overhead']:.1f} % bookkeeping in the task and {100 * b['idle']:.1f} % "
            f"idle (workers waiting at the start or the end)"
            + (f"; each worker process held at most {tp.worker_memory / 2**20:.0f} MiB"
               if tp.worker_memory else "") + ".")
    else:
        lines.append(f"Every one of the {tp.runs} runs was already stored: nothing computed.")
    done = frame[frame["status"] == "ok"]
    if len(done):
        per_run = float(done["wall_time"].mean() + done["build_time"].mean())
        n = 10_000
        gap = b["gaps"] * tp.compute / tp.computed if tp.computed and math.isfinite(
            b["gaps"]) else 0.0
        sched = 1e-3  # the scheduler's own time per task: Dask documents 200 µs to 1 ms
        limit = (per_run + gap) / sched  # workers beyond which the scheduler is the bottleneck
        walls = {w: max(n * (per_run + gap) / w, n * sched) for w in (100, 1000)}
        lines += ["", f"Sizing a {n:,}-run study of these runs on a cluster (dask-jobqueue for "
                  f"SLURM/PBS or dask-kubernetes; `--scheduler ADDRESS`, the same spec): one run "
                  f"costs {per_run:.3g} s on one core of this machine, so {n:,} runs are "
                  f"{n * per_run / 3600:.2g} core-hours. With W one-thread workers the wall time "
                  f"is about {n:,} × ({per_run:.3g} s + {1e3 * gap:.2g} ms between runs) / W — "
                  f"{_clock_h(walls[100])} on 100 workers, {_clock_h(walls[1000])} on 1000 — "
                  f"as long as the scheduler keeps up: at up to 1 ms of its own time per task "
                  f"(the upper end of Dask's documented 200 µs–1 ms) it limits the study beyond "
                  f"about {limit:,.0f} workers, where batching runs into fewer tasks would pay. "
                  f"Workers' start-up comes on top. Each stored row is about 1.5 kB "
                  f"({n * 1.5e3 / 1e6:.0f} MB for {n:,})."]
    return lines + [""]


def _clock_h(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
