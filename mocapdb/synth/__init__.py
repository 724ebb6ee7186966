"""The parametric swimmer: synthetic motions of known truth in every stroke and condition."""
