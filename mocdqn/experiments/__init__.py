"""The paper's experiments (Sec. 5.3) as resumable sweeps: ``protocols`` (what runs), ``runner``
(where and when: local processes or Ray, a lock, a time budget), ``store`` (results on disk),
``report`` (curves, figures, Table 1), ``paper`` (the settings the paper leaves open)."""
