"""The DynoLab web server.

Set before anything imports numpy or scipy, because OpenBLAS reads it once
when it loads: the server's matrices are 5×5 (a rig's discretisation at
every setup a request checks), far too small to gain from BLAS threads, and
with one BLAS thread pool per process shared by 64 request threads and the
grading workers, OpenBLAS's spinning threads cost the server a POST's CPU
three times over (26 → 8.5 ms a submission, measured in a 300-POST surge).
An operator's own setting wins.
"""

import os

for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
