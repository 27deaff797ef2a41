"""Chapter 5: maximal normalised sensitivities of F_MTC in the four contraction modes (Tables 5.2-5.6).

For each experiment of a mode's protocol set the L∞ norm max_t |S̃_λ(t)| of the relative
sensitivity S̃_λ = λ/F_MTC(t)·dF_MTC/dλ (Eq 3.13) is computed for every parameter; a table
has one row per parameter (groups SEE, PEE, isom, Hill, damping, eccentric, activation) and
one column per experiment.

Set-up of the thesis' Chapter 5 (MODEL.md §4H): the piglet soleus with Hatze activation
Λ_start (``start``), ℓ_SEE,0 = 0.045 m, ℓ_MTC,ref = 6.155 cm; the passive equilibrium is
recomputed for every perturbation (``initial="equilibrium"``). Settings the thesis does not
state are hillmj's protocol defaults (:mod:`hillmj.protocols`): isotonic from l_ref with a
0.05 m/s return ramp and a 1.6 s window; quick release from the σ = 1 equilibrium at l_ref,
released at 0.2 s, window 0.5 s; concentric from 0.97 l_ref (at l_ref the passive force
already lifts 100 g), stimulated from 0.5 s, window 1.0 s; sampling every 1 ms. Where F_MTC
passes through zero (a slack SEE after a quick release, MODEL.md §4I) S̃ is unbounded: samples
with |F_MTC| below ``floor`` (default F_max/100 for the dynamic modes, 0 for isometric, where
F_MTC ≥ 0.06 N) are left out of the maximum.

The same table can be computed by central differences of any simulator
(``method="central_difference"``, ``simulator=...``), which is how another engine (a MuJoCo
rig's transducer force) is compared with the reference model (:func:`compare_tables`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ..params import PARAMETER_GROUPS, Muscle
from ..presets import load_muscle
from ..protocols import Protocol, thesis_protocols
from .local import LocalSensitivity, Simulator, finite_difference_sensitivities, forward_sensitivities
from .thesis_values import THESIS_TABLES

__all__ = [
    "CHAPTER5_L_MTC_REF",
    "MODES",
    "SensitivityTable",
    "TableComparison",
    "chapter5_muscle",
    "chapter5_protocols",
    "sensitivity_table",
    "chapter5_tables",
    "row_maxima",
    "compare_tables",
    "compare_with_thesis",
    "table_markdown",
    "TABLE_5_2_ACCEPTANCE",
    "TABLE_5_2_DEVIATIONS",
    "DEVIATION_REASONS",
    "group_of",
    "maximum_phase",
    "default_floor",
]

CHAPTER5_L_MTC_REF = 0.06155
"""ℓ_MTC,ref of the Ch 2/5 simulations [m] (MODEL.md §2.3 item 6; Ch 4/7/9 print 0.0615)."""

MODES = ("isometric", "isotonic", "quick_release", "concentric")

COLUMN_LABELS = MappingProxyType(
    {
        "isometric": "l_MTC/l_MTC,ref",
        "isotonic": "F_ext [N]",
        "quick_release": "mass [kg]",
        "concentric": "mass [kg]",
        "all": "contraction mode",
    }
)


def group_of(name: str, activation: str = "hatze") -> str:
    """The Ch 5 parameter group (SEE, PEE, isom, Hill, damping, eccentric, Hatze/Zajac) of a name.

    ``activation`` decides the group of q0, which both activation models have.
    """
    own = "Hatze" if activation == "hatze" else "Zajac"
    if name in PARAMETER_GROUPS[own]:
        return own
    for group, names in PARAMETER_GROUPS.items():
        if name in names:
            return group
    return "initial"


def chapter5_muscle(**overrides: float) -> Muscle:
    """The Ch 5 muscle: piglet soleus, Hatze Λ_start, ℓ_MTC,ref = 6.155 cm (MODEL.md §4H)."""
    return load_muscle("piglet_soleus", activation="start", **{"l_mtc_ref": CHAPTER5_L_MTC_REF, **overrides})


def chapter5_protocols(mode: str) -> tuple[Protocol, ...]:
    """A mode's protocol set of Tables 5.2-5.5 (hillmj's defaults where the thesis is silent)."""
    return tuple(thesis_protocols(mode))


def column_value(protocol: Protocol) -> float:
    mode = protocol.mode
    if mode == "isometric":
        return float(protocol.l_mtc_rel)
    if mode == "isotonic":
        return float(protocol.load)
    return float(protocol.mass)


def default_floor(muscle: Muscle, mode: str) -> float:
    """|F_MTC| below which samples are left out of the normalised maximum [N]."""
    return 0.0 if mode == "isometric" else muscle.ce.f_max / 100.0


@dataclass(frozen=True, eq=False)
class SensitivityTable:
    """max_t |S̃_λ(t)| of one output for a set of experiments (one of Tables 5.2-5.6).

    Attributes:
        mode: contraction mode (``"all"`` for the row maxima of Table 5.6).
        columns: the experiments' defining values (l_MTC/l_ref, F_ext [N], mass [kg]) or mode
            names (Table 5.6).
        parameter_names: rows.
        values: the L∞ norms, shape (n_rows, n_columns) [-].
        argmax_time: time of each maximum [s] (NaN for Table 5.6).
        floor: |F_MTC| below which samples were left out [N].
        method, initial, engine: how the sensitivities were obtained.
        output: the normalised output (``"F_MTC"``).
    """

    mode: str
    columns: tuple
    parameter_names: tuple[str, ...]
    values: np.ndarray
    argmax_time: np.ndarray
    floor: float
    method: str
    initial: str
    engine: str = "reference"
    output: str = "F_MTC"

    @property
    def column_label(self) -> str:
        return COLUMN_LABELS.get(self.mode, "column")

    def value(self, parameter: str, column) -> float:
        """The entry of ``parameter`` in the column whose defining value is ``column``."""
        if parameter not in self.parameter_names:
            raise ValueError(f"parameter {parameter!r} is not a row: expected one of {', '.join(self.parameter_names)}")
        j = _column_index(self.columns, column)
        return float(self.values[self.parameter_names.index(parameter), j])

    def row_max(self) -> np.ndarray:
        """Row-wise maxima over the experiments (a column of Table 5.6)."""
        return np.nanmax(self.values, axis=1)

    def as_columns(self) -> dict:
        """CSV columns: group, parameter, then one column per experiment."""
        cols: dict = {"group": [group_of(n) for n in self.parameter_names], "parameter": list(self.parameter_names)}
        for j, c in enumerate(self.columns):
            cols[_column_name(c)] = self.values[:, j]
        return cols


def _column_name(c) -> str:
    return c if isinstance(c, str) else f"{c:g}"


def _column_index(columns, column) -> int:
    for j, c in enumerate(columns):
        if (isinstance(c, str) and c == column) or (not isinstance(c, str) and np.isclose(c, float(column))):
            return j
    raise ValueError(f"column {column!r} is not in the table: expected one of {list(columns)}")


def sensitivity_table(
    muscle: Muscle,
    mode: str,
    protocols: Sequence[Protocol] | None = None,
    *,
    parameters: Sequence[str] | None = None,
    initial: str = "equilibrium",
    output: str = "F_MTC",
    floor: float | None = None,
    dt: float = 1e-3,
    rtol: float = 1e-9,
    method: str = "forward",
    simulator: Simulator | None = None,
    engine: str = "reference",
    progress: Callable[[int, int], None] | None = None,
) -> SensitivityTable:
    """The table of max_t |S̃_λ(t)| for a protocol set (one of Tables 5.2-5.5).

    Args:
        muscle: the muscle (:func:`chapter5_muscle` for the thesis' set-up).
        mode: contraction mode; its protocol set is :func:`chapter5_protocols` unless
            ``protocols`` is given.
        parameters: rows (default all parameters of the muscle).
        initial: ``"equilibrium"`` (recomputed per perturbation, the thesis' choice) or
            ``"fixed"``.
        output: the normalised output.
        floor: |output| below which samples are left out [N] (default :func:`default_floor`).
        dt: sample interval [s].
        rtol: integrator tolerance (forward method).
        method: ``"forward"`` (sensitivity equations) or ``"central_difference"``.
        simulator: for ``"central_difference"``: the simulator (default the reference model).
        engine: label of the engine.
        progress: called as ``progress(done, total)`` after each experiment.
    """
    if method not in ("forward", "central_difference"):
        raise ValueError(f"method = {method!r} is invalid: expected 'forward' or 'central_difference'")
    protos = tuple(protocols) if protocols is not None else chapter5_protocols(mode)
    if not protos:
        raise ValueError("no protocols given: the table needs at least one experiment")
    for pr in protos:
        if pr.mode != mode:
            raise ValueError(f"protocol {pr!r} is a {pr.mode} experiment, not {mode}")
    fl = default_floor(muscle, mode) if floor is None else float(floor)
    runs: list[LocalSensitivity] = []
    for i, pr in enumerate(protos):
        if method == "forward":
            runs.append(forward_sensitivities(muscle, pr, parameters, initial=initial, dt=dt, rtol=rtol))
        else:
            runs.append(
                finite_difference_sensitivities(
                    muscle, pr, parameters, initial=initial, dt=dt, simulator=simulator, engine=engine
                )
            )
        if progress is not None:
            progress(i + 1, len(protos))
    values = np.empty((len(runs[0].parameter_names), len(runs)))
    times = np.empty_like(values)
    for j, run in enumerate(runs):
        s = np.abs(run.normalised(output, floor=fl))
        ok = ~np.all(np.isnan(s), axis=0)
        values[:, j] = np.where(ok, np.nanmax(np.where(np.isnan(s), -np.inf, s), axis=0), np.nan)
        times[:, j] = np.where(ok, run.t[np.argmax(np.where(np.isnan(s), -np.inf, s), axis=0)], np.nan)
    return SensitivityTable(
        mode=mode,
        columns=tuple(column_value(pr) for pr in protos),
        parameter_names=runs[0].parameter_names,
        values=values,
        argmax_time=times,
        floor=fl,
        method=method,
        initial=initial,
        engine=engine,
        output=output,
    )


def chapter5_tables(muscle: Muscle | None = None, **kwargs) -> dict[str, SensitivityTable]:
    """Tables 5.2-5.5 (isometric, isotonic, quick release, concentric) for the Ch 5 set-up."""
    m = chapter5_muscle() if muscle is None else muscle
    return {mode: sensitivity_table(m, mode, **kwargs) for mode in MODES}


def row_maxima(tables: Mapping[str, SensitivityTable]) -> SensitivityTable:
    """Table 5.6: the row-wise maxima of Tables 5.2-5.5, one column per mode."""
    modes = tuple(tables)
    first = tables[modes[0]]
    for t in tables.values():
        if t.parameter_names != first.parameter_names:
            raise ValueError("the tables have different rows; row maxima need the same parameters")
    values = np.column_stack([tables[m].row_max() for m in modes])
    return SensitivityTable(
        mode="all",
        columns=modes,
        parameter_names=first.parameter_names,
        values=values,
        argmax_time=np.full(values.shape, np.nan),
        floor=first.floor,
        method=first.method,
        initial=first.initial,
        engine=first.engine,
        output=first.output,
    )


# ----------------------------------------------------------------------------------------------
# comparison


@dataclass(frozen=True, eq=False)
class TableComparison:
    """Cell-by-cell comparison of a table with a reference (the thesis or another engine).

    A cell agrees if |ours - reference| <= rel_tol·|reference| + abs_tol; ``abs_tol`` covers
    the rounding of a printed reference (0.005 for two decimals).
    """

    mode: str
    columns: tuple
    parameter_names: tuple[str, ...]
    ours: np.ndarray
    reference: np.ndarray
    rel_tol: float
    abs_tol: float

    @property
    def agree(self) -> np.ndarray:
        return np.abs(self.ours - self.reference) <= self.rel_tol * np.abs(self.reference) + self.abs_tol

    @property
    def ratio(self) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.ours / self.reference

    def cells(self, agree: bool | None = None) -> list[tuple[str, object, float, float]]:
        """(parameter, column, ours, reference) for all cells, or those that (dis)agree."""
        mask = self.agree
        out = []
        for i, n in enumerate(self.parameter_names):
            for j, c in enumerate(self.columns):
                if agree is None or bool(mask[i, j]) == agree:
                    out.append((n, c, float(self.ours[i, j]), float(self.reference[i, j])))
        return out


def compare_tables(
    ours: SensitivityTable, reference: SensitivityTable, *, rel_tol: float = 0.1, abs_tol: float = 0.0
) -> TableComparison:
    """Compare two tables with the same rows and columns (e.g. a MuJoCo rig against the reference)."""
    if ours.parameter_names != reference.parameter_names or len(ours.columns) != len(reference.columns):
        raise ValueError("the tables have different rows or columns")
    return TableComparison(
        ours.mode, ours.columns, ours.parameter_names, ours.values, reference.values, rel_tol, abs_tol
    )


def compare_with_thesis(table: SensitivityTable, *, rel_tol: float = 0.1, abs_tol: float = 0.005) -> TableComparison:
    """Compare a Ch 5 table with the thesis' Table 5.2-5.5 of the same mode."""
    if table.mode not in THESIS_TABLES:
        raise ValueError(f"no thesis table for mode {table.mode!r}: expected one of {', '.join(THESIS_TABLES)}")
    ref = THESIS_TABLES[table.mode]
    ref_values = np.full(table.values.shape, np.nan)
    for j, c in enumerate(table.columns):
        jr = _column_index(ref["columns"], c)
        for i, n in enumerate(table.parameter_names):
            if n in ref["values"]:
                ref_values[i, j] = ref["values"][n][jr]
    return TableComparison(table.mode, table.columns, table.parameter_names, table.values, ref_values, rel_tol, abs_tol)


def table_markdown(
    table: SensitivityTable, comparison: TableComparison | None = None, *, digits: int = 2, title: str | None = None
) -> str:
    """A Markdown table; with a comparison each cell reads ``ours (reference)`` and cells
    outside the tolerance are marked with ``*``."""
    head = ["group", "parameter"] + [_column_name(c) for c in table.columns]
    lines = []
    if title:
        lines += [f"**{title}**", ""]
    lines.append("| " + " | ".join(head) + " |")
    lines.append("|" + "---|" * len(head))
    agree = comparison.agree if comparison is not None else None
    last_group = None
    for i, n in enumerate(table.parameter_names):
        g = group_of(n)
        cells = [g if g != last_group else "", n]
        last_group = g
        for j in range(len(table.columns)):
            v = table.values[i, j]
            cell = f"{v:.{digits}f}"
            if comparison is not None and np.isfinite(comparison.reference[i, j]):
                cell += f" ({comparison.reference[i, j]:.{digits}f})"
                if not agree[i, j]:
                    cell += "*"
            cells.append(cell)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# Table 5.2 against the thesis: the acceptance region and the documented deviations

_DYNAMIC = (
    PARAMETER_GROUPS["Hill"] + PARAMETER_GROUPS["damping"] + PARAMETER_GROUPS["eccentric"] + PARAMETER_GROUPS["Hatze"]
)

TABLE_5_2_ACCEPTANCE: tuple[tuple[str, float], ...] = tuple(
    [(n, c) for c in (0.88, 0.91, 0.94, 0.97) for n in THESIS_TABLES["isometric"]["values"]]
    + [(n, c) for c in (1.00, 1.03) for n in _DYNAMIC]
)
"""Cells of Table 5.2 that must agree within 10 % or carry a documented reason (issue 5)."""

DEVIATION_REASONS = MappingProxyType(
    {
        "passive": (
            "The maximum lies in the passive equilibrium before the stimulus (t < 0.1 s), where the PEE and the "
            "q0·F_max·F_isom force carry F_MTC. hillmj's value is the implicit-function-theorem sensitivity of that "
            "equilibrium (verified by central differences, and equal to the independent reproduction of MODEL.md "
            "§4H); the thesis' entries are 1.2-2.0 times smaller. The thesis is not self-consistent here: its "
            "Ch 4.3.2 averaged maxima (L_PEE0 10.6, l_CE,opt 14.1, l_SEE0 54.4) exceed the means of its own Table "
            "5.2 rows (1.3, 3.9, 49), which no set of runs can produce (MODEL.md §4K); hillmj's averaged maxima "
            "(3.0, 5.9, 20.1) lie between."
        ),
        "onset": (
            "The maximum lies within 100 ms after switch-on, where F_MTC is still small (below 1 N at 0.88-0.94). "
            "hillmj gives 12-32 % less than the thesis for l_SEE0 and ΔU_SEE,l at 0.88-0.94 (as does the "
            "independent reproduction of MODEL.md §4H), and a_rel,0 / D_SE at 1.03 differ by 35-46 %. The values "
            "do not move with the tolerance (1e-3 to 1e-9) or the sampling (0.1-1 ms); unexplained."
        ),
        "plateau": (
            "F_max at 0.97: hillmj's maximum is the plateau value 0.73 at switch-off; its passive value is 0.53 "
            "because the PEE already carries a third of the passive force there. A passive state carried by the "
            "q0·F_max force alone gives ≈ 1 (hillmj at 0.94: 0.995), so the thesis' 0.91 fits the smaller PEE "
            "share of its passive state (see 'passive')."
        ),
        "tail": (
            "The maximum lies in the relaxation after switch-off (t > 1.1 s), where F_MTC has fallen to a few "
            "newton and S̃ is a ratio of two small numbers that depends on how fast the force decays. The "
            "thesis' Fig 4.3(b) puts the peak of its (length-averaged) dynamic sensitivities 85 ms after "
            "switch-off; hillmj's lie 100-360 ms after it: the thesis' tail differs (MODEL.md §4H: at ≥ 1.06 "
            "its dynamic entries are about twice hillmj's)."
        ),
    }
)
"""Why a cell of Table 5.2 does not agree with the thesis, by where the maximum lies in time."""

TABLE_5_2_DEVIATIONS: Mapping[tuple[str, float], str] = MappingProxyType(
    {
        **{
            (n, 0.97): "passive"
            for n in ("l_see0", "delta_u_l", "f_pee", "l_pee0_rel", "nu_pee", "delta_w_des", "l_ce_opt")
        },
        **{(n, c): "onset" for n, c in (("l_see0", 0.88), ("a_rel0", 1.03), ("d_se", 1.03))},
        **{("delta_u_l", c): "onset" for c in (0.88, 0.91, 0.94)},
        ("f_max", 0.97): "plateau",
        **{(n, c): "tail" for n, c in (("l_see0", 0.91), ("l_see0", 0.94), ("s_e", 0.97), ("s_e", 1.00))},
        **{("q0", c): "tail" for c in (0.97, 1.00, 1.03)},
        **{("m", c): "tail" for c in (0.88, 0.91, 0.94, 0.97)},
        **{("nu", c): "tail" for c in (1.00, 1.03)},
    }
)
"""Cells of :data:`TABLE_5_2_ACCEPTANCE` outside 10 % (+0.005 rounding), each with the reason of
:data:`DEVIATION_REASONS` that matches where in time hillmj's maximum lies."""


def maximum_phase(t_max: float, t_on: float = 0.1, t_off: float = 1.1) -> str:
    """Where in an isometric pulse a maximum lies: passive, onset (< 100 ms after t_on), plateau, tail."""
    if t_max < t_on:
        return "passive"
    if t_max < t_on + 0.1:
        return "onset"
    if t_max <= t_off:
        return "plateau"
    return "tail"
