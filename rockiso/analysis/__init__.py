"""Analyses computed from runs: a sea state's assessment and the design search (on the batch
machinery of :mod:`rockiso.sweep`), the frequency response, linear references, calibration and the
paper's reproduction. Each module is imported by its own name (``rockiso.analysis.assess``)."""
