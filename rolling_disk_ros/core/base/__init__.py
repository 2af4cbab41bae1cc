"""The core's vocabulary: domain errors, units, domain and motion limits, the profile (9)."""
