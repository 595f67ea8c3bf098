//! Weighted EM for Gaussian mixtures, Anderson-Darling normality test and G-means.
