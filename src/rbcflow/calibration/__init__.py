"""Calibration: membrane parameters (kS, mu_m, kalpha, kB) estimated from a measurement.

The layer between the command line and the study (docs/architecture.md): an experiment file
(`experiment`, `data`, `parameters`), a coarse design (`design`), a surrogate of the simulated
observables (`surrogate`), a weighted least-squares fit refined by direct simulations
(`estimate`, `store`), its intervals and what the data cannot identify (`intervals`), the
simulations as sweeps (`simulate`), the outputs (`outputs`, `figure`) and the entry points
(`api`); its validation by recovery of known parameters from synthetic experiments (`recovery`,
`validation`: `rbcflow validate calibration`). It uses the study, the run's summary and the
configuration, never the solver. docs/calibration.md describes the file, the method and the
outputs.
"""
