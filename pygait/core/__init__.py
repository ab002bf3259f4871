"""The vocabulary every layer shares: sides and roles, errors, coordinate names and signs,
gravity and atomic file output."""
