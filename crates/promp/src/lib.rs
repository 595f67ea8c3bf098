//! Probabilistic Movement Primitives: basis functions, ridge projection, likelihood, conditioning, sampling.
