"""The thesis' worked examples with known answers, on which the general solvers are proven
before they are applied to the muscle.

* :mod:`~hillmj.examples.toy` — the linear-quadratic optimal-control problems of Ch 6
  (Examples 6.2.2 and 6.2.3) with their correct continuous optima.
* :mod:`~hillmj.examples.dengue` — the dengue transmission model of Ch 8 with two controls.
* :mod:`~hillmj.examples.linear_system` — aggressive space mapping on a random linear system
  (Ex 9.1.7/9.1.9).
* :mod:`~hillmj.examples.sobol_functions` — the Ishigami and Sobol' G functions of global
  sensitivity analysis, whose indices are known in closed form.
* :mod:`~hillmj.examples.plots`, :mod:`~hillmj.examples.report` — their figures and the tables of
  ``hillmj ocp --examples`` and ``hillmj asm --linear-example``.
"""
