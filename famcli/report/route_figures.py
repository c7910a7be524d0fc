"""The report of ``famcli analyze route``: tables, summary, score matrices and figures (matplotlib).

- :func:`write_route_report` — fills an output folder (built atomically by the
  caller) from :func:`famcli.analysis.route.evaluate_route`.

- :func:`plot_score_matrices` — each representation's queries × reference
  familiarity matrix, the ground-truth band outlined, each query's chosen match
  marked (green right, red wrong); with sequence matching a second row shows the
  SeqSLAM scores and their matches.
- :func:`plot_recall_at_k` — recall@k against k per representation, single
  frames solid, sequences dashed, random rankings dotted.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from famcli.report.figures import _label, _panels, figure_name, save_figure

__all__ = ["write_route_report", "plot_score_matrices", "plot_recall_at_k", "ROUTE_FIGURES", "QUERIES_WITHOUT_TRUTH"]

#: What summary.json says about a query with no reference frame within the tolerance.
QUERIES_WITHOUT_TRUTH = ("left out of recall@k and of the PR curve's recall; its best match counts as a false "
                         "positive in the PR curve whenever it is accepted")

#: File names of the two figures.
ROUTE_FIGURES = ("fig-score-matrix.png", "fig-recall-at-k.png")


def _thumbnail(scores, truth):
    """A score matrix (or a :class:`ScoreThumbnail` already filled) and its truth, at the thumbnail's bins."""
    from famcli.analysis.route_blocks import ScoreThumbnail, SparseTruth

    if isinstance(scores, ScoreThumbnail):
        thumb = scores
    else:
        S = np.asarray(scores, dtype=np.float64)
        thumb = ScoreThumbnail(*S.shape)
        thumb.add(0, S)
    sparse = truth if isinstance(truth, SparseTruth) else SparseTruth.from_dense(truth)
    return thumb, thumb.image(), thumb.truth(sparse)


def _panel(ax, thumb, shown: np.ndarray, truth: np.ndarray, match: np.ndarray, correct: np.ndarray,
           title: str) -> None:
    n_q, n_r = thumb.n_queries, thumb.n_reference
    # Each row scaled to 0..1 (familiarity's scale differs between queries, the ranking within a row is what
    # counts); a long traversal is shown in bins of frames, each the mean of its scaled scores.
    ax.imshow(shown, aspect="auto", origin="upper", cmap="viridis", interpolation="nearest",
              extent=(-0.5, n_r - 0.5, n_q - 0.5, -0.5))
    rows, cols = shown.shape
    if truth.any() and min(rows, cols) >= 2:
        x = (np.arange(cols) + 0.5) * thumb.col_bin - 0.5
        y = (np.arange(rows) + 0.5) * thumb.row_bin - 0.5
        ax.contour(x, y, truth.astype(float), levels=[0.5], colors="white", linewidths=0.8, linestyles="--")
    elif truth.any():  # one row or one column of bins: no grid to contour, so each true bin is outlined
        from matplotlib.patches import Rectangle

        for q, r in zip(*np.nonzero(truth)):
            ax.add_patch(Rectangle((r * thumb.col_bin - 0.5, q * thumb.row_bin - 0.5), thumb.col_bin,
                                   thumb.row_bin, fill=False, edgecolor="white", linewidth=0.8, linestyle="--"))
    q = np.arange(n_q)
    ax.scatter(match[correct], q[correct], s=6, c="limegreen", marker="o", linewidths=0, label="right match")
    ax.scatter(match[~correct], q[~correct], s=6, c="red", marker="o", linewidths=0, label="wrong match")
    ax.set_xlim(-0.5, n_r - 0.5)
    ax.set_ylim(n_q - 0.5, -0.5)
    binned = f" (bins of {thumb.row_bin}×{thumb.col_bin} frames)" if thumb.row_bin * thumb.col_bin > 1 else ""
    ax.set_title(title + binned, fontsize=9)
    ax.set_xlabel("reference frame")
    ax.set_ylabel("query frame")


def plot_score_matrices(scores: Mapping, truth, matches: Mapping[str, tuple[np.ndarray, np.ndarray]],
                        sequence_scores: Mapping | None = None,
                        sequence_matches: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
                        sequence_label: str = "sequence", ax=None):
    """Score matrices with the ground-truth band (white dashed outline) and each query's match.

    Parameters
    ----------
    scores : name → (n_queries, n_reference) familiarity, or its ScoreThumbnail
        A matrix longer than :data:`~famcli.analysis.route_blocks.THUMBNAIL_CELLS` a side is shown in bins.
    truth : (n_queries, n_reference) bool, or a SparseTruth
    matches : name → (match index per query, whether it is right)
    sequence_scores, sequence_matches : optional second row, the same for sequence matching
    ax : Axes or sequence of Axes, optional
        One per panel (rows × representations); default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    names = list(scores)
    rows = 2 if sequence_scores else 1
    fig, axes = _panels(ax, rows, len(names), (3.6 * len(names) + 0.4, 3.4 * rows + 0.4))
    for j, name in enumerate(names):
        _panel(axes[0, j], *_thumbnail(scores[name], truth), *matches[name], f"{_label(name)}: single frames")
        if rows == 2:
            _panel(axes[1, j], *_thumbnail(sequence_scores[name], truth), *sequence_matches[name],
                   f"{_label(name)}: {sequence_label}")
    axes[0, 0].legend(loc="lower left", fontsize=7, markerscale=2)
    # one column of panels is narrow: the title then takes two lines rather than being cut at the figure's edges
    sep = "\n" if len(names) == 1 else " "
    fig.suptitle(f"Familiarity of query to reference frames{sep}(each row scaled to 0–1; band: ground truth)", fontsize=9)
    fig.tight_layout()
    return fig


def plot_recall_at_k(recall: Mapping[str, Sequence[float]], sequence_recall: Mapping[str, Sequence[float]] | None = None,
                     chance: Sequence[float] | None = None, sequence_label: str = "sequence", ax=None):
    """recall@k against k: one colour per representation; dashed after sequence matching; chance dotted.

    ``ax``: the Axes to draw in (default a new figure). Returns the figure.
    """
    import matplotlib

    fig, axes = _panels(ax, 1, 1, (5.5, 4.0))
    ax = axes[0, 0]
    colours = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (name, r) in enumerate(recall.items()):
        k = np.arange(1, len(r) + 1)
        ax.plot(k, r, "-o", ms=3, color=colours[i % len(colours)], label=f"{_label(name)}")
        if sequence_recall and name in sequence_recall:
            ax.plot(k, sequence_recall[name], "--s", ms=3, color=colours[i % len(colours)],
                    label=f"{_label(name)}, {sequence_label}")
    if chance is not None:
        ax.plot(np.arange(1, len(chance) + 1), chance, ":", color="grey", label="random ranking")
    ax.set_xlabel("k (best-scoring reference frames)")
    ax.set_ylabel("recall@k")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _route_summary(result, reference, query, memory: str, ground_truth: Mapping, sequence: Mapping | None,
                   extra_summary: Mapping | None) -> dict:
    """summary.json of a route evaluation: its inputs, ground truth and every representation's metrics."""
    names = list(result.names)
    n_truth = result.n_queries_with_truth

    def per(metrics: Mapping, key: str) -> dict:
        return {name: metrics[name].summary()[key] for name in names if name in metrics}

    summary = {
        "representations": names,
        "memory": memory,
        "reference": {"dataset": str(reference.root), "n_frames": len(reference)},
        "query": {"dataset": str(query.root), "n_frames": len(query)},
        "ground_truth": dict(ground_truth),
        "n_reference": len(reference),
        "n_queries": n_truth,
        "n_queries_total": len(query),
        "n_queries_without_truth": len(query) - n_truth,
        "queries_without_truth": QUERIES_WITHOUT_TRUTH,
        "recall_at_k": per(result.single, "recall_at_k"),
        "pr_auc": per(result.single, "pr_auc"),
        "f1_max": per(result.single, "f1_max"),
        "chance_recall_at_k": [float(v) for v in result.chance_recall_at_k],
        "sequence": None if not sequence else {
            **dict(sequence),
            "recall_at_k": per(result.sequence, "recall_at_k"),
            "pr_auc": per(result.sequence, "pr_auc"),
            "f1_max": per(result.sequence, "f1_max"),
        },
        "score_files": {name: Path(path).name for name, path in result.matrix_files.items()},
        "block_rows": result.block_rows,
        **dict(extra_summary or {}),
    }
    return summary


def _matches_table(result, reference, query):
    """matches.csv: each query's best reference frame, its score and whether it is correct, per representation."""
    import pandas as pd

    names = list(result.names)
    qf = query.frames
    table = pd.DataFrame({"query": np.arange(len(query)), "file": qf["file"].to_numpy(),
                          "true_reference_frames": result.ground_truth.counts()})
    rf = reference.frames["file"].to_numpy()
    for name in names:
        for prefix, metrics in (("", result.single), ("sequence_", result.sequence)):
            if name in metrics:
                m = metrics[name]
                table[f"{name}_{prefix}match"] = m.match
                table[f"{name}_{prefix}match_file"] = rf[m.match]
                table[f"{name}_{prefix}score"] = m.confidence
                table[f"{name}_{prefix}correct"] = m.correct
        if name in result.sequence_speed:
            table[f"{name}_sequence_speed"] = result.sequence_speed[name]
    for name in names:  # after the matches, so that the columns above keep their places
        for prefix, reductions in (("", result.reductions), ("sequence_", result.sequence_reductions)):
            if name in reductions:
                table[f"{name}_{prefix}best_true_score"] = reductions[name].best_true
                table[f"{name}_{prefix}best_false_score"] = reductions[name].best_false
    return table


def write_route_report(folder: os.PathLike | str, result, reference, query, memory: str,
                       ground_truth: Mapping, sequence: Mapping | None = None,
                       extra_summary: Mapping | None = None, figure_format: str = "png",
                       dpi: float | None = None, figures: bool = True) -> dict[str, Path]:
    """Write ``table.csv``, ``table.md``, ``summary.json``, ``matches.csv`` and the figures (``figures=False``: none).

    The score matrices ``scores-<name>.npy`` are in the folder already when the evaluation wrote them
    (``evaluate_route(matrix_dir=…)``); their names go into ``summary.json``.

    Parameters
    ----------
    result : famcli.analysis.route.RouteEvaluation
    reference, query : famcli.dataset.Dataset
    memory : str
        The memory kind (for the table title).
    ground_truth : mapping
        How the ground truth was made, e.g. ``{"by": "pose", "tolerance_m": 1.0}``.
    sequence : mapping, optional
        The sequence-matching parameters (``length``, ``speeds``, ``contrast_radius``) when it ran.
    figure_format : {"png", "svg", "pdf"}, dpi : float, optional
        The figures' file format and resolution.
    """
    from famcli.report import _write_json
    from famcli.report.tables import write_table_csv, write_table_md

    folder = Path(folder)
    names = list(result.names)
    top_k = len(result.chance_recall_at_k)
    n_truth = result.n_queries_with_truth
    seq_label = f"sequences of {sequence['length']}" if sequence else ""
    frame = result.to_frame()
    header = list(frame.columns)
    rows = frame.astype(object).values.tolist()
    paths = {"table.csv": write_table_csv(folder / "table.csv", header, rows)}
    shown = [0, 1, 4, 9] if top_k >= 10 else list(range(top_k))
    md_header = ["representation", "matching"] + [f"R@{k + 1}" for k in shown if k < top_k] + ["PR area", "max F1"]
    md_rows = [[r[0], r[1]] + [r[3 + k] for k in shown if k < top_k] + r[-2:] for r in rows]
    tol = ground_truth.get("tolerance_m")
    gt_note = (f"ground truth by pose: a reference frame within {tol:g} m" if tol is not None else
               f"ground truth by order: reference frames within {ground_truth.get('tolerance_frames')} positions")
    notes = [f"{len(query)} query frames of {query.name} against {len(reference)} reference frames of "
             f"{reference.name}; {n_truth} queries have a true reference frame ({gt_note})",
             f"queries without one: {QUERIES_WITHOUT_TRUTH}"]
    paths["table.md"] = write_table_md(folder / "table.md", f"Route recognition ({memory} memory)", md_header,
                                       md_rows, notes)

    summary = _route_summary(result, reference, query, memory, ground_truth, sequence, extra_summary)
    _write_json(folder / "summary.json", summary)
    paths["summary.json"] = folder / "summary.json"
    for path in result.matrix_files.values():
        paths[Path(path).name] = Path(path)
    table = _matches_table(result, reference, query)
    table.to_csv(folder / "matches.csv", index=False, float_format="%.10g")
    paths["matches.csv"] = folder / "matches.csv"
    single = {n: (result.single[n].match, result.single[n].correct) for n in names}
    seq_matches = None
    if result.sequence:
        seq_matches = {n: (result.sequence[n].match, result.sequence[n].correct) for n in names}
    if not figures:
        return paths
    figs = (plot_score_matrices(result.thumbnails, result.ground_truth, single, result.sequence_thumbnails or None,
                                seq_matches, seq_label),
            plot_recall_at_k({n: result.single[n].recall_at_k for n in names},
                             {n: result.sequence[n].recall_at_k for n in result.sequence},
                             result.chance_recall_at_k, seq_label))
    for name, fig in zip(ROUTE_FIGURES, figs):
        name = figure_name(name, figure_format)
        paths[name] = save_figure(fig, folder / name, dpi=dpi, figure_format=figure_format)
    return paths
