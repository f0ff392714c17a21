//! The estimator on the nominal plant.
