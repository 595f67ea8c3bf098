//! Ground-truth segmentation metrics and encoding lengths.
