//! Cut candidates, segment enumeration and exact log-space message passing over all segmentations.
