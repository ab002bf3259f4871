"""The gravitational acceleration every layer uses: the plant's (Pinocchio's default), the
internal models', the subject's units and a trial's loads."""

__all__ = ["GRAVITY"]

#: m/s^2, along -z.
GRAVITY = 9.81
