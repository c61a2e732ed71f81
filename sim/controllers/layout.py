"""Where each controller keeps its parameters (one row of floats per
session) and its state (another row), so one compiled kernel can step
sessions that run different controllers side by side."""

KINDS = ("open_loop", "pid", "afc", "rc", "acfc", "spalc", "smc")
K_OPEN, K_PID, K_AFC, K_RC, K_ACFC, K_SPALC, K_SMC = range(len(KINDS))

LOOPS = ("velocity", "position")
LOOP_VELOCITY, LOOP_POSITION = range(2)

# Parameter row.
C_KIND = 0
C_LOOP = 1
C_KP = 2
C_KI = 3
C_KD = 4
C_DFILT = 5
C_UMIN = 6
C_UMAX = 7
C_AFC_OMEGA = 8
C_AFC_GAIN = 9
C_RC_LEN = 10
C_RC_POLE = 11
C_RC_GAIN = 12
C_ACFC_K = 13
C_ACFC_MU = 14
C_PLANT_M = 15  # nominal τ/K of the plant, s·V/(rad/s)
C_PLANT_K = 16  # nominal K, (rad/s)/V
C_SP_ALPHA = 17
C_SP_LAMBDA = 18
C_SP_GAIN = 19
C_SP_PERIOD = 20
C_SMC_LAW = 21
C_SMC_A1 = 22
C_SMC_K = 23
C_SMC_KV = 24
C_SMC_KC = 25
C_SMC_KS = 26
C_SMC_PHI = 27
C_DERIV_ON_ERROR = 28
CTRL_LEN = 29

# State row.
S_INTEG = 0
S_DTERM = 1
S_YPREV = 2
S_TH1 = 3
S_TH2 = 4
S_RC_Q = 5
S_RC_W = 6
S_Z = 7
S_AHAT = 8
S_DIST = 9
S_SP_N = 10
S_SP_READ = 11
S_STARTED = 12
S_UPREV = 13
S_SURFACE = 14
S_THPREV = 15
STATE_LEN = 16

#: Pairs (distance, â) SPALC keeps; it appends only when s has grown by
#: s_p / SPALC_PER_PERIOD, so the ring spans a period whatever the speed.
SPALC_PER_PERIOD = 4096
SPALC_RING = 2 * SPALC_PER_PERIOD
