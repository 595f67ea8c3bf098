//! Probabilistic Segmentation (ProbS): learn movement primitive libraries from unlabeled demonstrations.
