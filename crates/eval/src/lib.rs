//! Evaluation of movement primitive libraries: encoding length, LOOCV, baselines (EM-GMM, BP-AR-HMM) and ground-truth metrics.
