"""Session directories: the one home of session file I/O (format version 1).

    <sessions dir>/<id>/
      session.json                 the manifest (written atomically)
      raw/<step>.csv               samples, appended and flushed as they arrive
      fits/<NNNN>/<step>.json      fit revisions 0001, 0002, ...: never overwritten
      fits/<NNNN>/residuals/<step>-train.csv, <step>-validation.csv
      calibration.json             the newest combined calibration (written atomically)
      session.json.damaged         a damaged manifest `recovery` wrote a new one in place of

A process killed mid-capture leaves the step `incomplete` with every flushed row intact; a step
that completes records the sha256 of its raw file, checked on every read. Nothing here unpickles.

Several processes may record into one session at once (a capture in each SSH tab, the app beside
a script): the manifest is re-read and written back under a lock on the session's folder, and a
step being recorded holds a lock on its raw file, so no process drops another's step or writes
into it. Both are `flock` locks, which the OS releases when a process dies.
"""
