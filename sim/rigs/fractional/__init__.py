"""The fractional-horsepower rig: a DC motor driving a hysteresis brake.

``params`` (the rig's physics and instruments), ``brake``, ``loads``,
``kernel`` (the compiled closed loop), ``batch`` (the batched engine),
``stepwise`` (one period at a time, for student code and boards),
``settings`` (its declared settings) and ``experiment_keys`` (the keys the
published experiments share).
"""
