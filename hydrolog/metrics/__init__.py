"""The figures, defined once (docs/design.md "Figures, defined once"), below everything that
reports them: estimation, replay, live mode, the pipeline and the report all take them from here.

tracking : per-joint and load-point tracking (max |e|, RMSE, IAE, 95th percentile)
segments : per constant-load segment: convergence, settled statistics (Table 3), coverage
"""
