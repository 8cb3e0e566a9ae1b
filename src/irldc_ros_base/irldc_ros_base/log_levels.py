"""Saying a line at a severity chosen at run time.

rclpy binds one severity to each call site of a logger ("Logger severity cannot be changed between
calls"), so ``getattr(logger, level)(text)`` ends the node the second time it is called with another
level. :func:`log_at` gives each severity its own call site.
"""


def log_at(logger, level: str, text: str):
    """``level``: "debug", "info", "warning" or "error"."""
    if level == "error":
        logger.error(text)
    elif level == "warning":
        logger.warning(text)
    elif level == "debug":
        logger.debug(text)
    else:
        logger.info(text)
