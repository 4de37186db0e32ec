"""The run layer: one loading/relaxation run, from a configuration to its run directory.

``start`` (new and resumed runs), ``runner`` (the time loop), ``protocol`` (the phases and their
criteria), ``acceleration`` (the adaptive time acceleration's choice), ``fitting`` (t_L, t_R),
``summary`` (summary.json, defined once), ``cost`` and ``duration`` (the one cost model: memory,
phase lengths, steps), ``speed`` (this machine's time per step against the model's),
``preflight`` (what a run checks before it starts, for a sweep's points),
``checkpoints``, ``snapshots``, ``plots``, ``progress``, ``signals``, ``pacing`` and ``testhooks``.
It imports the solver and the layers below it; the study sees only its configuration in and its
summary out.
"""
