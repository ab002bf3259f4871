"""The vocabulary every layer shares: sides and roles, errors, coordinate names and signs,
and atomic file output."""
