//! Built-in tasks (seeded generators mimicking the ProbS paper's experiments) and loaders for real motion data.
