"""Studies: Monte-Carlo and parameter sweeps over many missions (``dngvf sweep``), each cell a Ray task.

Modules, one concept each: :mod:`~missions.sweep.study` (the study file, its axes and the cells they
span, every value checked by the mission's own reader), :mod:`~missions.sweep.cells` (one cell run
headless, wherever Ray puts it), :mod:`~missions.sweep.results` (the study directory: manifest, the
cells' results written atomically, ``results.csv``), :mod:`~missions.sweep.run` (the Ray runtime,
progress, cancellation), :mod:`~missions.sweep.stats` and :mod:`~missions.sweep.plots` (what
``dngvf compare DIR`` prints and draws for a study).

Nothing is imported here: :mod:`missions.compare` reads study directories through
:mod:`~missions.sweep.results` and :mod:`~missions.sweep.stats`, and must not pull in the simulator
(or Ray) that :mod:`~missions.sweep.cells` and :mod:`~missions.sweep.run` import.
"""
