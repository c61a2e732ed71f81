"""The dynamic dynamometer (paper 000): a drive machine and an LV-controlled load machine.

``params`` (the two machines, the transducer), ``loads`` (the loads to
emulate), ``lv`` (Local Vector control of the load machine), ``kernel``,
``batch``, ``settings`` and ``experiment_keys``.
"""
