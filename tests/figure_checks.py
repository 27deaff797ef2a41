"""What every hillmj figure must satisfy (issue 17), checked on the Figure a plot function returns:

- every axes with data has a y label, and an x label on it or on the axes below it in its column
  (a y label on it or on an axes to its left in its row); every label names a unit, ``[...]``,
  unless its ticks are names (a bar chart's parameters);
- every data line is identified: it has a legend entry (or looks like one; a line named but in
  no legend is a problem), or its axis label
  says which line it is (``solid``/``dashed``/``dotted``), or it is the only kind of line in
  an axes without a legend (its axis label names it); guides (``gid == "guide"``) are exempt;
- no legend covers a data point of any axes;
- no two entries of one legend with different labels share colour, line style and marker.
"""

from __future__ import annotations

import re

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgba
from matplotlib.lines import Line2D

from hillmj.plotstyle import GUIDE

_UNIT = re.compile(r"\[[^\]]*\]")
_STYLE_WORDS = {"solid": "-", "dashed": "--", "dotted": ":", "dash-dotted": "-."}


def _key(artist) -> tuple:
    if isinstance(artist, Line2D):
        return ("line", to_rgba(artist.get_color()), artist.get_linestyle(), artist.get_marker())
    if isinstance(artist, PolyCollection):
        return ("band", tuple(np.round(artist.get_facecolor()[0], 3)) if len(artist.get_facecolor()) else None)
    return (type(artist).__name__, id(artist))


def _data_axes(fig):
    return [ax for ax in fig.axes if ax.get_visible() and ax.get_label() != "<colorbar>" and ax.has_data()]


def _legends(fig):
    out = [lg for lg in fig.legends]
    out += [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return out


def _categorical(axis) -> bool:
    texts = [t.get_text() for t in axis.get_ticklabels() if t.get_text()]
    return bool(texts) and not all(re.fullmatch(r"[−\-+0-9.,e$^{}\\mathdefault ×]*", t) for t in texts)


def figure_problems(fig) -> list[str]:
    """Every violation of the rules above, as readable strings (empty: the figure passes)."""
    FigureCanvasAgg(fig).draw()
    problems = []
    axes = _data_axes(fig)
    boxes = {ax: ax.get_position() for ax in axes}
    legends = _legends(fig)
    legend_keys: dict[tuple, set] = {}
    for lg in legends:
        own: dict[tuple, set] = {}
        for handle, text in zip(lg.legend_handles, lg.get_texts()):
            own.setdefault(_key(handle), set()).add(text.get_text())
            legend_keys.setdefault(_key(handle), set()).add(text.get_text())
        for key, labels in own.items():
            if len(labels) > 1 and key[0] != "band":
                problems.append(f"legend entries {sorted(labels)} share colour and style {key[1:]}")
    for ax in axes:
        name = ax.get_title() or fig.get_suptitle() or "axes"
        b = boxes[ax]
        for which, axis, label_of, others in (
            ("y", ax.yaxis, lambda a: a.get_ylabel(),
             [o for o in axes if abs(boxes[o].y0 - b.y0) < 1e-3 and boxes[o].x0 < b.x0]),
            ("x", ax.xaxis, lambda a: a.get_xlabel(),
             [o for o in axes if abs(boxes[o].x0 - b.x0) < 1e-3 and boxes[o].y0 < b.y0]),
        ):  # fmt: skip
            if not label_of(ax) and not any(t.get_text() for t in axis.get_ticklabels()):
                continue  # no tick labels: the axis is shared with a labelled neighbour
            labels = [label_of(ax)] + [label_of(o) for o in others]
            text = next((t for t in labels if t), "")
            if not text and not _categorical(axis):
                problems.append(f"{name}: no {which} label")
            elif text and not _UNIT.search(text) and not _categorical(axis):
                problems.append(f"{name}: {which} label {text!r} names no unit")
        lines = [ln for ln in ax.get_lines() if ln.get_visible() and ln.get_gid() != GUIDE]
        unlabelled = {}
        for ln in lines:
            x, y = (np.atleast_1d(np.asarray(v, dtype=object)) for v in ln.get_data())
            if ln.get_transform() != ax.transData and x.size == 2:  # axhline/axvline
                if ln.get_label().startswith("_") and _key(ln) not in legend_keys:
                    unlabelled.setdefault(_key(ln), ln)
                continue
            if _key(ln) in legend_keys:
                continue
            if not ln.get_label().startswith("_"):  # named, but the name is in no legend
                problems.append(f"{name}: line {ln.get_label()!r} is in no legend")
                continue
            words = (ax.get_ylabel() + " " + ax.get_xlabel()).lower()
            if any(w in words and ln.get_linestyle() == ls for w, ls in _STYLE_WORDS.items()):
                continue
            unlabelled.setdefault(_key(ln), ln)
        if len(unlabelled) > 1 or (unlabelled and ax.get_legend() is not None):
            problems.append(f"{name}: {len(unlabelled)} kind(s) of line without a legend entry or label")
        # legends over data
        pts = []
        for ln in lines:
            if ln.get_transform() != ax.transData:
                continue
            xy = np.column_stack([np.asarray(v, dtype=float) for v in ln.get_data()])
            xy = xy[np.all(np.isfinite(xy), axis=1)]
            if xy.size:
                pts.append(ax.transData.transform(xy))
        if not pts:
            continue
        pts = np.concatenate(pts)
        inside_ax = ax.get_window_extent()
        pts = pts[(pts[:, 0] >= inside_ax.x0) & (pts[:, 0] <= inside_ax.x1) & (pts[:, 1] >= inside_ax.y0)
                  & (pts[:, 1] <= inside_ax.y1)]  # fmt: skip
        for lg in legends:
            box = lg.get_window_extent()
            hit = (pts[:, 0] > box.x0) & (pts[:, 0] < box.x1) & (pts[:, 1] > box.y0) & (pts[:, 1] < box.y1)
            if hit.any():
                problems.append(f"{name}: a legend covers {int(hit.sum())} data points")
    return problems


def legend_styles(fig) -> list[tuple]:
    """The (colour, line style, marker) of every legend entry with a line handle."""
    return [_key(h) for lg in _legends(fig) for h in lg.legend_handles if isinstance(h, Line2D)]
