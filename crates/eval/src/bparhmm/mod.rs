//! The Beta Process Autoregressive HMM baseline (Fox et al. 2009/2014).
