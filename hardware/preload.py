"""What the rig loops' forkserver imports before it forks them: the loop, with its kernels compiled."""

from . import realtime

realtime.warm_up()
