"""Analysis of trained policies: transfer across scenarios, the paired comparison (`compare`), the
plots and their data."""
