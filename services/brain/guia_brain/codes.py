"""The brain's error codes (400-499), in acks and incidents."""

ERR_REFUSED = 401  # the command is not accepted now (state, missing field)
ERR_UNSAFE = 402  # a teleop move into a sensed obstacle
ERR_BUMPER = 403
ERR_TOUR = 410  # the tour could not be loaded
ERR_UNREACHABLE = 420
ERR_BLOCKED = 421
ERR_CHARGER = 430
ERR_FAULT = 440
ERR_LOST = 450  # the localizer lost the robot: stopped until found
ERR_SERVICE = 460  # a service the brain needs is gone (its liveliness token)
