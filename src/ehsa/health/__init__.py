"""Health: a model fitted to measured records — the fit file, the objective, the
optimizers, the uncertainty, the verdicts — and fleets of records."""
