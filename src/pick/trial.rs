//! The simulated bin-picking trial.
