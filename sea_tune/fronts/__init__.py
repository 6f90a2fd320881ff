"""Trade-off fronts over the certified tuner, robustness to plant error, and the executors that run them.

A front is planned, run and collected, each in its own module:

* :mod:`.metrics`: the metrics a front is drawn in, one name each, shared by the API, the CLI and the JSON;
* :mod:`.spec`: :class:`FrontSpec`, the method and schedule settings;
* :mod:`.plan`: :func:`preflight`, which checks a request and plans it (anchors, the grid of bounds);
* :mod:`.tasks`: :class:`TaskKey`, the typed task outcomes, and the functions that run on a worker;
* :mod:`.run`: :func:`front` and :func:`run_plan`, the three waves of the schedule;
* :mod:`.collect`: the outcomes assembled into a :class:`Front`;
* :mod:`.result`: :class:`Front`, :class:`Curve`, :class:`FrontPoint` and dominance;
* :mod:`.robust`: :func:`robustness` of one tuning to errors in the plant's parameters;
* :mod:`.executors`: serial, process-pool and Dask executors, and the task runner they share.
"""
