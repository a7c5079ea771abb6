"""The brain's error codes (400-499), in acks and incidents."""

E_REFUSED = 401  # the command is not accepted now (state, missing field)
E_UNSAFE = 402  # a teleop move into a sensed obstacle
E_BUMPER = 403
E_TOUR = 410  # the tour could not be loaded
E_UNREACHABLE = 420
E_BLOCKED = 421
E_CHARGER = 430
E_FAULT = 440
