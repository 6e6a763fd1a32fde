"""Everything the reports share: files (markdown, CSV), number formatting, tables, figures,
and the run report (``report.md`` of a run folder).

An experiment's ``report(rows, out_dir)`` writes its tables with :func:`markdown_table` and
:func:`write_markdown` / :func:`write_csv`, formats numbers with :func:`fmt`, and draws with
the pyplot of :func:`pyplot` (matplotlib's file backend, chosen once here), saved by
:func:`save_figure`. :func:`write_report` puts a run's summary table (mean ± std per grid
point, the paper's numbers beside it), the experiment's own outputs and its failures into
``report.md``.

matplotlib is imported only by the functions that draw, so that trials (and the runner's pool
workers) never load it.
"""

from __future__ import annotations

import csv
import math
import numbers
import os
import statistics
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from teamloc.experiments.registry import PaperTable, get
from teamloc.experiments.runner import (
    REPORT,
    RESULTS,
    RESULTS_CSV,
    RunError,
    grid_points,
    load_records,
    point_key,
    read_manifest,
    rows_of,
)

MISSING = "–"  # a table cell without a finite value
DPI = 120

# ---------------------------------------------------------------------------------------------
# Files


def write_csv(path: str | Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Rows of dicts as CSV; the header is the union of the rows' keys, in first-seen order.

    Parameters
    ----------
    path : str or Path
        The file to write.
    rows : sequence of mappings
        One dict per line; missing keys are empty cells.

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    >>> import tempfile
    >>> p = write_csv(Path(tempfile.mkdtemp()) / "t.csv", [{"a": 1}, {"a": 2, "b": 0.5}])
    >>> p.read_text().splitlines()
    ['a,b', '1,', '2,0.5']
    """
    keys = list(dict.fromkeys(k for r in rows for k in r))
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    return path


def write_table_csv(path: str | Path, header: Sequence[str], rows: Iterable[Sequence]) -> Path:
    """A table as CSV: a header line, then one line per row of cells.

    Parameters
    ----------
    path : str or Path
        The file to write.
    header : sequence of str
        Column names.
    rows : iterable of sequences
        The cells of each line (written with ``str``).

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    >>> import tempfile
    >>> p = write_table_csv(Path(tempfile.mkdtemp()) / "t.csv", ["x", "y"], [[1, "a"]])
    >>> p.read_text().splitlines()
    ['x,y', '1,a']
    """
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(rows)
    return path


def write_markdown(path: str | Path, lines: Sequence[str]) -> Path:
    """Lines of markdown as a file (ending with a newline).

    Parameters
    ----------
    path : str or Path
        The file to write.
    lines : sequence of str
        The lines, without newlines.

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    >>> import tempfile
    >>> write_markdown(Path(tempfile.mkdtemp()) / "t.md", ["# t", "", "text"]).read_text()
    '# t\\n\\ntext\\n'
    """
    path = Path(path)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------------
# Numbers and tables


def fmt(value: Any, spec: str = ".3g") -> str:
    """A table cell: a real number formatted by ``spec``, a non-finite one as ``–``; integers,
    booleans and anything else as ``str``.

    Parameters
    ----------
    value : object
        The cell's value.
    spec : str, default ".3g"
        A format specification for real numbers (``format(value, spec)``).

    Returns
    -------
    str
        The cell.

    Examples
    --------
    >>> fmt(3.14159), fmt(2.0, ".1f"), fmt(float("nan")), fmt(1800), fmt("open")
    ('3.14', '2.0', '–', '1800', 'open')
    """
    if isinstance(value, bool | np.bool_ | numbers.Integral) or not isinstance(value, numbers.Real):
        return str(value)
    if not math.isfinite(value):
        return MISSING
    return format(value, spec)


def mean_pm_std(mean: float, std: float) -> str:
    """``mean ± std`` as papers print them: the std to 2 significant digits, the mean to match.

    Parameters
    ----------
    mean, std : float
        The statistics.

    Returns
    -------
    str
        The text.

    Examples
    --------
    >>> mean_pm_std(1.23456, 0.0123), mean_pm_std(12345.0, 2e5)
    ('1.235 ± 0.012', '1.23e+04 ± 2e+05')
    """
    if 1e-3 <= std < 1e5:
        decimals = max(0, 1 - math.floor(math.log10(std)))
        return f"{mean:.{decimals}f} ± {std:.{decimals}f}"
    return f"{mean:.3g} ± {std:.2g}"


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    """A markdown table: the header line, the rule, one line per row.

    Parameters
    ----------
    header : sequence of str
        Column titles.
    rows : iterable of sequences of str
        The cells of each row (already formatted, e.g. with :func:`fmt`).

    Returns
    -------
    list of str
        The table's lines.

    Examples
    --------
    >>> markdown_table(["n", "error"], [["4", fmt(0.01234)]])
    ['| n | error |', '|---|---|', '| 4 | 0.0123 |']
    """
    lines = ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
    return lines + ["| " + " | ".join(cells) + " |" for cells in rows]


def summary_stats(values: Iterable[float]) -> tuple[float, float, float, int]:
    """Mean, sample standard deviation, median and count of the finite values.

    Parameters
    ----------
    values : iterable of float
        Values; NaN and infinities are left out.

    Returns
    -------
    tuple of (float, float, float, int)
        ``(mean, std, median, count)``; the std is 0 for one value, all NaN for none.

    Examples
    --------
    >>> summary_stats([1.0, 2.0, float("nan"), 6.0])
    (3.0, 2.6457513110645907, 2.0, 3)
    """
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if not len(v):
        return float("nan"), float("nan"), float("nan"), 0
    std = float(v.std(ddof=1)) if len(v) > 1 else 0.0
    return float(v.mean()), std, float(np.median(v)), len(v)


def ordered(values: Iterable[Any], order: Sequence[Any]) -> list[Any]:
    """The distinct ``values`` in a preferred ``order``, unknown ones after them, sorted.

    Parameters
    ----------
    values : iterable
        Values present (e.g. one grid parameter over all rows).
    order : sequence
        The preferred order.

    Returns
    -------
    list
        The distinct values.

    Examples
    --------
    >>> ordered(["walls", "2", "x", "2"], ["2", "3", "walls"])
    ['2', 'walls', 'x']
    """
    present = set(values)
    return [v for v in order if v in present] + sorted(present - set(order))


# ---------------------------------------------------------------------------------------------
# Figures


def pyplot():
    """matplotlib's pyplot on the file (Agg) backend: reports draw without a display.

    Returns
    -------
    module
        ``matplotlib.pyplot``.

    Examples
    --------
    >>> plt = pyplot()
    >>> plt.get_backend().lower()
    'agg'
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path, dpi: int = DPI) -> Path:
    """Lay out, save and close a figure.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or Path
        The image file (its suffix chooses the format).
    dpi : int, default 120
        Resolution.

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    >>> import tempfile
    >>> fig, ax = pyplot().subplots()
    >>> save_figure(fig, Path(tempfile.mkdtemp()) / "f.png").stat().st_size > 0
    True
    """
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path


def plot_cdf(ax, values: np.ndarray, *args, **kwargs) -> None:
    """The empirical distribution function of ``values`` as a step line (nothing if empty).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    values : numpy.ndarray
        The sample (already cleaned of NaN).
    *args, **kwargs
        Passed to ``ax.step`` (line style, label, ...).

    Examples
    --------
    >>> fig, ax = pyplot().subplots()
    >>> plot_cdf(ax, np.array([3.0, 1.0, 2.0]), label="x")
    >>> ax.lines[0].get_ydata().tolist()
    [0.3333333333333333, 0.6666666666666666, 1.0]
    """
    e = np.sort(values)
    if len(e):
        ax.step(e, np.arange(1, len(e) + 1) / len(e), *args, where="post", **kwargs)


def log_bars(ax, x, stats: Sequence[tuple[float, float, float, int]], width: float, label: str):
    """Bars of means with standard-deviation whiskers and median ticks, for a log axis.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    x : numpy.ndarray
        (g,) bar positions.
    stats : sequence of tuple
        (g,) :func:`summary_stats` of each bar.
    width : float
        Bar width.
    label : str
        Legend label.

    Returns
    -------
    matplotlib.container.BarContainer
        The bars.

    Examples
    --------
    >>> fig, ax = pyplot().subplots()
    >>> bars = log_bars(ax, np.arange(2), [summary_stats([1, 2]), summary_stats([3])], 0.4, "a")
    >>> len(bars)
    2
    """
    means = np.array([s[0] for s in stats])
    stds = np.array([s[1] for s in stats])
    # A log axis: the lower whisker stops short of zero.
    yerr = np.vstack([np.minimum(stds, 0.9 * means), stds])
    bars = ax.bar(x, means, width, yerr=yerr, capsize=2, label=label)
    ax.scatter(x, [s[2] for s in stats], marker="_", s=60, color="k", zorder=3)
    return bars


def component_colours(components) -> list[tuple[float, float, float, float]]:
    """One RGBA colour per component, in the given order: tab20 colours by decreasing size
    for components of three or more nodes, grey for two-node components.

    Parameters
    ----------
    components : sequence
        Objects with a ``nodes`` array (``estimators.bearing.RigidComponent``).

    Returns
    -------
    list of tuple
        RGBA colours.

    Examples
    --------
    >>> from types import SimpleNamespace as C
    >>> component_colours([C(nodes=[0, 1]), C(nodes=[1, 2, 3])])[0]
    (0.6, 0.6, 0.6, 1.0)
    """
    from matplotlib import colormaps

    cmap = colormaps["tab20"]
    order = sorted(range(len(components)), key=lambda k: -len(components[k].nodes))
    out: list[tuple[float, float, float, float]] = [(0.6, 0.6, 0.6, 1.0)] * len(components)
    colour = 0
    for k in order:
        if len(components[k].nodes) > 2:
            out[k] = cmap(colour % 20)
            colour += 1
    return out


def draw_components(ax, positions, edges, components, walls=(), pillars=(), node_values=None):
    """Top view of a global-bearing problem (Kennedy et al. Fig. 5 style).

    Every edge is coloured by its maximal rigid component (:func:`component_colours`; grey,
    thin: two-node components), walls are drawn as thick lines, pillars as discs, nodes as
    dots.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    positions : numpy.ndarray
        (n, >= 2) node positions; x and y are drawn.
    edges : numpy.ndarray
        (m, 2) the problem's edges (the components' ``edges`` index them).
    components : sequence
        Rigid components (``nodes`` and ``edges`` arrays).
    walls : numpy.ndarray, optional
        (w, 4) wall segments ``x0, y0, x1, y1``.
    pillars : numpy.ndarray, optional
        (p, 3) pillars ``x, y, radius``.
    node_values : numpy.ndarray, optional
        (n,) values that colour the nodes (default black).

    Returns
    -------
    matplotlib.collections.PathCollection
        The nodes' scatter (for a colour bar).

    Examples
    --------
    >>> from types import SimpleNamespace as C
    >>> fig, ax = pyplot().subplots()
    >>> comp = C(nodes=np.array([0, 1, 2]), edges=np.array([0, 1]))
    >>> dots = draw_components(ax, np.eye(3)[:, :2], np.array([[0, 1], [1, 2]]), [comp])
    >>> len(ax.collections)
    2
    """
    plt = pyplot()
    from matplotlib.collections import LineCollection

    p = np.asarray(positions, dtype=float)[:, :2]
    e = np.asarray(edges, dtype=int).reshape(-1, 2)
    for c, col in zip(components, component_colours(components), strict=True):
        segs = np.stack([p[e[c.edges, 0]], p[e[c.edges, 1]]], axis=1)
        lw = 2.2 if len(c.nodes) > 2 else 1.0
        ax.add_collection(LineCollection(segs, colors=[col], linewidths=lw))
    for x0, y0, x1, y1 in np.asarray(walls, dtype=float).reshape(-1, 4):
        ax.plot([x0, x1], [y0, y1], color="k", lw=4, solid_capstyle="butt")
    for x, y, rad in np.asarray(pillars, dtype=float).reshape(-1, 3):
        ax.add_patch(plt.Circle((x, y), rad, color="k"))
    if node_values is None:
        return ax.scatter(p[:, 0], p[:, 1], s=14, color="k", zorder=3)
    return ax.scatter(
        p[:, 0], p[:, 1], s=30, c=node_values, cmap="viridis", edgecolors="k", zorder=3
    )


# ---------------------------------------------------------------------------------------------
# The run report: report.md with a mean ± std table (the paper's numbers beside it), the
# experiment's own tables and plots, the failures; results.csv for spreadsheets.


def write_report(out_dir: str | os.PathLike[str]) -> Path:
    """Write ``report.md`` and ``results.csv`` for a (possibly unfinished) run folder.

    The summary table is written even when the experiment's own report fails; the failure is
    then raised after ``report.md`` is written.

    Parameters
    ----------
    out_dir : str or path-like
        A folder written by :func:`~teamloc.experiments.runner.run`.

    Returns
    -------
    Path
        The ``report.md`` written.

    Raises
    ------
    teamloc.experiments.runner.RunError
        If the folder is not a run folder, or the experiment's own report failed.

    Examples
    --------
    >>> write_report("runs/k1")  # doctest: +SKIP
    PosixPath('runs/k1/report.md')
    """
    out = Path(out_dir)
    manifest = read_manifest(out)
    exp = get(manifest["experiment"])
    records = load_records(out)
    total = math.prod(len(v) for v in manifest["grid"].values()) * manifest["trials"]
    ok = sum(r["status"] == "ok" for r in records)
    _write_records_csv(out / RESULTS_CSV, records)

    lines = [f"# {exp.name}", "", exp.description.strip(), ""]
    lines += _run_facts(manifest, total, len(records), ok)
    lines += ["", "## Summary", ""]
    lines += _summary_table(manifest, records, exp.paper)

    failure = None
    try:
        outputs = exp.report(rows_of(records), out)
    except Exception as exc:  # still write what we have; say why the rest is missing
        failure = f"{type(exc).__name__}: {exc}"
        outputs = []
        lines += ["", f"**The experiment's report failed:** `{failure}`"]
    if outputs:
        lines += ["", "## Tables and figures", ""]
    for path in outputs:
        lines += _embed(Path(path), out)
    lines += _failures(records)
    report = out / REPORT
    report.write_text("\n".join(lines).rstrip() + "\n", encoding="utf-8")
    if failure:
        raise RunError(f"{exp.name}'s report failed ({failure}); wrote the summary to {report}")
    return report


def _run_facts(manifest: dict[str, Any], total: int, done: int, ok: int) -> list[str]:
    grid = ", ".join(f"`{k}` ∈ {{{', '.join(map(str, v))}}}" for k, v in manifest["grid"].items())
    fixed = ", ".join(f"`{k}` = {v}" for k, v in manifest["fixed"].items())
    facts = [
        f"- Grid: {grid or '(none)'}; {manifest['trials']} trials per grid point.",
        f"- Fixed: {fixed or '(none)'}.",
        f"- Trials: {done} of {total} done, {ok} ok, {done - ok} failed.",
    ]
    if manifest.get("overrides"):
        facts.append(
            "- Overrides: " + " ".join(f"`--set {s}`" for s in manifest["overrides"]) + "."
        )
    return facts


Column = tuple[str, Callable[[dict[str, Any], list[dict[str, Any]]], str]]


def _summary_table(
    manifest: dict[str, Any], records: list[dict[str, Any]], paper: PaperTable | None
) -> list[str]:
    """Mean ± std (sample std over trials) of every numeric column, one line per grid point."""
    by_point: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        by_point.setdefault(point_key(r["point"]), []).append(r)
    columns = _summary_columns(manifest, records, paper)
    rows = []
    for point in grid_points(manifest):
        rs = by_point.get(point_key(point), [])
        rows.append([cell(point, rs) for _, cell in columns])
    table = markdown_table([name for name, _ in columns], rows)
    notes = ["", "Cells are mean ± sample standard deviation over the successful trials."]
    if paper is not None:
        notes.append(f"Columns marked (paper): {paper.source}.")
    return table + notes


def _summary_columns(
    manifest: dict[str, Any], records: list[dict[str, Any]], paper: PaperTable | None
) -> list[Column]:
    """The summary's columns: grid parameters, trial counts, each metric (and the paper's)."""
    metrics: dict[str, None] = {}  # numeric columns in first-seen order
    for r in records:
        if r["status"] == "ok":
            for k, v in r["row"].items():
                if _is_number(v):
                    metrics.setdefault(k)
    params = set(manifest["grid"]) | set(manifest["fixed"])
    paper_metrics: list[str] = []
    if paper is not None:
        paper_metrics = list(dict.fromkeys(k for row in paper.rows for k in row if k not in params))
    columns: list[Column] = []
    for key in manifest["grid"]:
        columns.append((key, lambda p, rs, key=key: str(p[key])))
    # '#' keeps these apart from result columns named ok/failed.
    columns.append(("#ok", lambda p, rs: str(sum(r["status"] == "ok" for r in rs))))
    columns.append(("#failed", lambda p, rs: str(sum(r["status"] != "ok" for r in rs))))
    for m in list(metrics) + [m for m in paper_metrics if m not in metrics]:
        if m in metrics:
            columns.append((m, lambda p, rs, m=m: _mean_std(rs, m)))
        if m in paper_metrics:
            columns.append((f"{m} (paper)", lambda p, rs, m=m: _paper_value(paper, params, p, m)))
    return columns


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float)  # bools count: their mean is a rate


def _mean_std(records: list[dict[str, Any]], metric: str) -> str:
    values = [
        float(r["row"][metric])
        for r in records
        if r["status"] == "ok" and _is_number(r["row"].get(metric))
    ]
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return MISSING if not values else f"({len(values)} non-finite)"
    mean = statistics.fmean(finite)
    text = mean_pm_std(mean, statistics.stdev(finite)) if len(finite) > 1 else f"{mean:.4g}"
    if len(finite) < len(values):
        text += f" ({len(values) - len(finite)} non-finite)"
    return text


def _paper_value(paper: PaperTable, params: set[str], point: dict[str, Any], metric: str) -> str:
    for row in paper.rows:
        keys = [k for k in row if k in params]
        if metric in row and all(_same(row[k], point.get(k)) for k in keys):
            return fmt(row[metric], ".4g")
    return MISSING


def _same(a: Any, b: Any) -> bool:
    if _is_number(a) and _is_number(b):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def _embed(path: Path, out: Path) -> list[str]:
    rel = Path(os.path.relpath(path.resolve(), out.resolve())).as_posix()
    if path.suffix.lower() == ".md":
        return [f"### {path.stem}", "", path.read_text(encoding="utf-8").strip(), ""]
    if path.suffix.lower() in (".png", ".svg", ".jpg", ".jpeg"):
        return [f"![{path.stem}]({rel})", ""]
    return [f"- [{path.name}]({rel})", ""]


def _failures(records: list[dict[str, Any]], limit: int = 20) -> list[str]:
    failed = [r for r in records if r["status"] != "ok"]
    if not failed:
        return []
    lines = ["", "## Failed trials", "", "| point | trial | seed | error |", "|---|---|---|---|"]
    for r in failed[:limit]:
        point = ", ".join(f"{k}={v}" for k, v in r["point"].items())
        error = r["error"].replace("|", "\\|").replace("\n", " ")
        lines.append(f"| {point} | {r['trial']} | {r['seed']} | {error} |")
    if len(failed) > limit:
        lines.append(f"\n{len(failed) - limit} more: see {RESULTS} (tracebacks there too).")
    return lines


def _write_records_csv(path: Path, records: list[dict[str, Any]]) -> None:
    """Flat CSV of all records: parameters, trial, seed, status, duration, row, error."""
    flat = [
        {
            **r["point"],
            "trial": r["trial"],
            "seed": r["seed"],
            "status": r["status"],
            "duration_s": r.get("duration_s"),
            **r.get("row", {}),
            "error": r.get("error", ""),
        }
        for r in records
    ]
    write_csv(path, flat)
