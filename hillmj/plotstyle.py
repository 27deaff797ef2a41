"""One plotting style for every figure hillmj draws (:mod:`hillmj.plots` and the analyses'
``plots`` modules): a fixed colour and line style per parameter, so that the same parameter
looks the same in every sensitivity figure; distinct styles for generic series; the units of
the model's quantities; legends placed beside the data, never over it; and the "top k, the
rest as a grey band" encoding of many curves.

Nothing here writes files or touches pyplot's global state: the helpers draw on the axes they
are given.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .params import HATZE_PARAMETER_NAMES, MTC_PARAMETER_NAMES, ZAJAC_PARAMETER_NAMES

__all__ = [
    "COLORS",
    "LINESTYLES",
    "PARAMETER_ORDER",
    "DATA_COLOR",
    "OTHERS_COLOR",
    "GUIDE",
    "METHOD_STYLES",
    "method_style",
    "parameter_style",
    "parameter_styles",
    "series_styles",
    "sequential_colors",
    "unit_of",
    "quantity_label",
    "ranked",
    "draw_ranked",
    "draw_ranked_bars",
    "bar_legend_handles",
    "legend_outside",
    "legend_below",
    "guide_line",
]

COLORS: tuple[str, ...] = (
    "#1f77b4",  # blue
    "#ff7f0e",  # orange
    "#2ca02c",  # green
    "#d62728",  # red
    "#9467bd",  # purple
    "#8c564b",  # brown
    "#e377c2",  # pink
    "#17becf",  # cyan
    "#bcbd22",  # olive
    "#000000",  # black
)
"""Ten colours that stay apart from each other and from the grey of data and "others" (matplotlib's
tab10 with its grey replaced by black)."""

LINESTYLES: tuple = ("-", "--", "-.", (0, (1, 1.5)))
"""Line styles, combined with :data:`COLORS` to give 40 distinct series styles."""

_TIERS: tuple[tuple[str, ...], ...] = (
    # solid, colours 0-9: the ten largest row maxima of Table 5.6 (hillmj sensitivity tables on
    # the Ch 5 muscle), largest first, so that the lines a reader looks at first differ in colour
    ("l_see0", "f_max", "l_ce_opt", "l_pee0_rel", "delta_u_l", "b_rel0", "d_se", "a_rel0", "delta_w_asc",
     "delta_u_nll"),
    # dashed: the next ten; Hatze's m, nu, rho_c, q0, l_rho in colours 3-7, apart from the top three
    ("r_se", "nu_pee", "f_e", "m", "nu", "rho_c", "q0", "l_rho", "nu_asc", "delta_f_see0"),
    # dash-dotted: the Ch 3 quantities in colours their panel's activation parameters do not have
    # (q_init, sigma, l_ce_rel: 0-2; tau, beta: 8, 9), then the rest; dotted is left for names
    # outside this list (see parameter_styles)
    ("q_init", "sigma", "l_ce_rel", "delta_w_des", "f_pee", "s_e", "nu_des", "l_ce_init", "tau", "beta"),
)  # fmt: skip

PARAMETER_ORDER: tuple[str, ...] = tuple(
    dict.fromkeys(
        MTC_PARAMETER_NAMES
        + HATZE_PARAMETER_NAMES
        + ZAJAC_PARAMETER_NAMES
        # the activation analyses of Ch 3 (Λ_Z, Λ_H) and the initial conditions (Eq 3.12)
        + ("q_init", "sigma", "l_ce_rel", "l_ce_init")
    )
)
"""Every parameter name the analyses report, in the fixed order of :meth:`hillmj.Muscle.to_array`
(the 19 MTC parameters, then Hatze's, then Zajac's), then the Ch 3 and initial-condition names."""

_SLOT: dict[str, int] = {name: 10 * tier + k for tier, names in enumerate(_TIERS) for k, name in enumerate(names)}
"""Each parameter's style: colour ``COLORS[slot % 10]``, line style ``LINESTYLES[slot // 10]``. The
first ten (solid, ten colours) are the largest entries of Table 5.6; every Ch 3 panel (Λ_Z, Λ_H)
has its names in distinct colours."""

DATA_COLOR = "0.55"
"""Recorded data, reference curves and true stimulations: grey, drawn thick and underneath."""

OTHERS_COLOR = "0.82"
"""The band that summarises the parameters outside the top k."""

GUIDE = "guide"
"""The ``gid`` of lines that are guides to the eye (zero lines, identity lines), not data."""


METHOD_STYLES: dict[str, tuple[str, str, float]] = {
    "ocp": ("k", "-", 1.6),
    "direct": ("tab:blue", "--", 1.2),
    "asm": ("tab:red", "-.", 1.2),
    "rl": ("tab:green", ":", 1.4),
    "ocp_tv": ("tab:orange", "-", 1.2),
}
"""Colour, line style and width of each reconstruction method, in every reconstruction figure."""


def method_style(method: str) -> tuple[str, str, float]:
    """:data:`METHOD_STYLES` of a method (purple dotted for any other)."""
    return METHOD_STYLES.get(method, ("tab:purple", ":", 1.2))


def _style(k: int) -> dict:
    return {"color": COLORS[k % len(COLORS)], "linestyle": LINESTYLES[(k // len(COLORS)) % len(LINESTYLES)]}


def parameter_style(name: str) -> dict:
    """``color`` and ``linestyle`` of a parameter, the same in every figure.

    Raises:
        KeyError: a name outside :data:`PARAMETER_ORDER` (use :func:`parameter_styles`).
    """
    return _style(_SLOT[name])


def parameter_styles(names: Sequence[str]) -> dict[str, dict]:
    """The styles of ``names``: the fixed :func:`parameter_style` of every known name, and for
    other names (a test function's x1, x2, ...) first the ten dotted styles no parameter has,
    then those of the parameters not in ``names``: up to 40 names, no two share colour and
    line style."""
    known = {n: _SLOT[n] for n in names if n in _SLOT}
    n_styles = len(COLORS) * len(LINESTYLES)
    free = iter([k for k in range(len(_SLOT), n_styles)] + [k for k in range(len(_SLOT)) if k not in known.values()])
    return {n: _style(known[n]) if n in known else _style(next(free)) for n in names}


def series_styles(n: int) -> list[dict]:
    """``n`` distinct styles for unordered series (models, methods): colours first, then line
    styles."""
    return [_style(k) for k in range(n)]


def sequential_colors(n: int, cmap: str = "viridis") -> list:
    """``n`` colours along a sequential colour map, for ordered series (lengths, loads, masses);
    the light yellow end is left out so that every line shows on white."""
    from matplotlib import colormaps

    cm = colormaps[cmap]
    return [cm(x) for x in np.linspace(0.0, 0.85, max(n, 1))][:n]


_UNITS = {
    "q": "-",
    "sigma": "-",
    "l_CE": "m",
    "l_MTC": "m",
    "l_SEE": "m",
    "v_MTC": "m/s",
    "v_CE": "m/s",
    "F_MTC": "N",
    "F_SEE": "N",
    "F_PEE": "N",
    "F_CE": "N",
    "F_SDE": "N",
}


def unit_of(quantity: str) -> str:
    """The SI unit of a model output (:data:`hillmj.sensitivity.local.OUTPUT_NAMES`), "-" for
    dimensionless ones.

    Raises:
        KeyError: an unknown quantity.
    """
    return _UNITS[quantity]


def quantity_label(quantity: str) -> str:
    """An axis label ``"F_MTC [N]"`` of a model output."""
    return f"{quantity} [{unit_of(quantity)}]"


def ranked(measure: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the ``k`` largest entries of ``measure`` (largest first; NaN counts as 0) and
    of the rest (in their original order)."""
    m = np.nan_to_num(np.asarray(measure, dtype=float), nan=0.0)
    order = np.argsort(-m, kind="stable")
    return order[:k], np.sort(order[k:])


def draw_ranked(
    ax,
    x: np.ndarray,
    values: np.ndarray,
    names: Sequence[str],
    *,
    k: int = 6,
    measure: np.ndarray | None = None,
    lw: float = 1.4,
    styles: dict[str, dict] | None = None,
    transform=None,
) -> list[str]:
    """Draw the ``k`` columns of ``values`` (shape (n_x, n_names)) with the largest ``measure``
    (default: max |value| over x) in their parameter styles, and the rest as one grey band
    from their smallest to their largest value, labelled "others". ``transform`` maps the
    values before drawing (e.g. a clip); the ranking uses the untransformed ones.

    Returns:
        the names drawn as lines, largest measure first.
    """
    values = np.asarray(values, dtype=float)
    if measure is None:
        measure = np.nanmax(np.abs(np.where(np.isfinite(values), values, np.nan)), axis=0, initial=0.0)
    styles = styles if styles is not None else parameter_styles(names)
    top, rest = ranked(measure, k)
    shown = transform(values) if transform is not None else values
    if rest.size:
        with np.errstate(all="ignore"):
            lo = np.nanmin(np.where(np.isfinite(shown[:, rest]), shown[:, rest], np.nan), axis=1)
            hi = np.nanmax(np.where(np.isfinite(shown[:, rest]), shown[:, rest], np.nan), axis=1)
        ax.fill_between(x, lo, hi, color=OTHERS_COLOR, lw=0, zorder=0.5,
                        label=f"other {rest.size} parameter{'s' if rest.size > 1 else ''} (range)")  # fmt: skip
    for j in top:
        ax.plot(x, shown[:, j], lw=lw, label=names[j], **styles[names[j]])
    return [names[j] for j in top]


def draw_ranked_bars(
    ax,
    values: np.ndarray,
    names: Sequence[str],
    *,
    second: np.ndarray | None = None,
    xlabel: str = "",
    k: int | None = None,
) -> list[str]:
    """A horizontal bar chart of ``values`` per name, largest at the top, each bar in its
    parameter's colour; with ``second`` (e.g. the total index next to the first-order one) a
    hatched outline bar of it behind each bar (:func:`bar_legend_handles` names the two).
    ``k`` keeps only the k largest.

    Returns:
        the names drawn, largest first.
    """
    values = np.nan_to_num(np.asarray(values, dtype=float), nan=0.0)
    key = values if second is None else np.maximum(values, np.nan_to_num(np.asarray(second, dtype=float)))
    order, _ = ranked(key, len(names) if k is None else k)
    styles = parameter_styles(names)
    y = np.arange(order.size)[::-1]
    colors = [styles[names[j]]["color"] for j in order]
    if second is not None:
        sec = np.nan_to_num(np.asarray(second, dtype=float), nan=0.0)
        ax.barh(y, sec[order], height=0.8, color="none", edgecolor=colors, hatch="////", lw=0.8)
    ax.barh(y, values[order], height=0.45 if second is not None else 0.7, color=colors)
    ax.set_yticks(y, [names[j] for j in order], fontsize=7)
    both = values if second is None else np.maximum(values, np.nan_to_num(np.asarray(second, dtype=float)))
    for yy, j in zip(y, order):
        if both[j] == 0:  # invisible as a bar (and on a log axis): say it
            ax.text(0.01, yy, "0", transform=ax.get_yaxis_transform(), va="center", fontsize=6, color="0.4")
    ax.set_ylim(-0.7, order.size - 0.3)

    ax.set_xlabel(xlabel)
    return [names[j] for j in order]


def bar_legend_handles(labels: tuple[str, str]) -> list:
    """Legend entries, in neutral grey, for :func:`draw_ranked_bars` with ``second``: a filled
    bar (``labels[0]``, the values) and a hatched outline (``labels[1]``, the second values)."""
    from matplotlib.patches import Patch

    return [Patch(facecolor="0.45", label=labels[0]),
            Patch(facecolor="none", edgecolor="0.45", hatch="////", label=labels[1])]  # fmt: skip


def legend_outside(ax, handles=None, labels=None, *, fontsize: float = 7, title: str | None = None, **kw):
    """A legend to the right of ``ax``, outside its data area (constrained layout makes room)."""
    if handles is not None:
        kw["handles"] = handles
    if labels is not None:
        kw["labels"] = labels
    return ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=fontsize,
                     title=title, title_fontsize=fontsize, frameon=False, **kw)  # fmt: skip


def legend_below(ax, handles=None, labels=None, *, ncol: int = 3, fontsize: float = 7, **kw):
    """A legend under ``ax`` (below its x label), outside its data area."""
    if handles is not None:
        kw["handles"] = handles
    if labels is not None:
        kw["labels"] = labels
    return ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), borderaxespad=0.0, ncol=ncol,
                     fontsize=fontsize, frameon=False, **kw)  # fmt: skip


def guide_line(ax, value: float = 0.0, *, axis: str = "y", **kw):
    """A thin grey horizontal (``axis="y"``) or vertical line marking a reference value; it
    carries the :data:`GUIDE` gid, so figure checks know it is not a data series."""
    style = {"color": "0.75", "lw": 0.6, "zorder": 0, "gid": GUIDE, **kw}
    return ax.axhline(value, **style) if axis == "y" else ax.axvline(value, **style)
