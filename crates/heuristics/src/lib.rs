//! Over-segmentation heuristics: zero-velocity, curvature, velocity extrema, low velocity.
