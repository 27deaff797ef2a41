"""Local and global sensitivity analysis, parameter estimation and experiment design (thesis Ch 3-5).

Modules:

* :mod:`~hillmj.sensitivity.local` — forward sensitivities of every state and output of an
  experiment (Eqs 3.9, 3.12, 4.3-4.5), central differences of any simulator, second order.
* :mod:`~hillmj.sensitivity.activation` — Ch 3: Zajac's and Hatze's activation ODEs alone,
  first and second order (Eq 3.11), closed forms 3.18-3.21.
* :mod:`~hillmj.sensitivity.tables` — Ch 5: Tables 5.2-5.6 and their comparison with the thesis.
* :mod:`~hillmj.sensitivity.portraits` — Ch 5.2: Figs 5.6-5.9 and Table 5.1.
* :mod:`~hillmj.sensitivity.global_sa` — VBS/TSI (Eq 3.15), Ishigami and Sobol-G, the muscle.
* :mod:`~hillmj.sensitivity.sweep` — parallel (local workers or Dask), resumable model sweeps.
* :mod:`~hillmj.sensitivity.estimation` — Ch 4: switching times, EMD, least squares, twin experiment.
* :mod:`~hillmj.sensitivity.design` — Ch 4.3.4: the S_e experiment design.
* :mod:`~hillmj.sensitivity.plots` — the figures (matplotlib Figures, never saved here).
* :mod:`~hillmj.sensitivity.report` — what ``hillmj sensitivity`` and ``hillmj estimate`` write.
"""

from .activation import ActivationSensitivity, activation_sensitivities, second_order_extremes
from .design import rectangle_wave, se_design_search, se_norms
from .estimation import (
    Experiment,
    FitResult,
    SwitchingTimes,
    bundled_experiments,
    experiment_from_recording,
    fit_parameters,
    residual_norms,
    switching_times,
    twin_experiment,
    twin_recordings,
)
from .global_sa import MuscleResponse, Problem, SobolResult, muscle_problem, sobol_analysis, sobol_indices
from .local import (
    LocalSensitivity,
    finite_difference_sensitivities,
    forward_sensitivities,
    second_order_sensitivities,
)
from .sweep import run_sweep
from .tables import (
    SensitivityTable,
    chapter5_muscle,
    chapter5_tables,
    compare_tables,
    compare_with_thesis,
    row_maxima,
    sensitivity_table,
)

__all__ = [
    "LocalSensitivity",
    "forward_sensitivities",
    "finite_difference_sensitivities",
    "second_order_sensitivities",
    "ActivationSensitivity",
    "activation_sensitivities",
    "second_order_extremes",
    "SensitivityTable",
    "sensitivity_table",
    "chapter5_muscle",
    "chapter5_tables",
    "row_maxima",
    "compare_tables",
    "compare_with_thesis",
    "Problem",
    "SobolResult",
    "MuscleResponse",
    "muscle_problem",
    "sobol_analysis",
    "sobol_indices",
    "run_sweep",
    "Experiment",
    "experiment_from_recording",
    "bundled_experiments",
    "SwitchingTimes",
    "FitResult",
    "switching_times",
    "fit_parameters",
    "residual_norms",
    "twin_recordings",
    "twin_experiment",
    "rectangle_wave",
    "se_norms",
    "se_design_search",
]
