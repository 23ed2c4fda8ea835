"""The simulator's tolerances and outcome codes, each named and documented.

The compiled kernels (:mod:`pipeline.control.simulate_kernel`) read them as compile-time
constants; :mod:`pipeline.control.simulate` reads them without importing numba.
"""

# ---- event scanner (Python reference: simulate._Scanner) --------------------------------
STEP_FRACTION = 0.25      # grid step × |rate| of the fastest live term of g
MAX_STEP = 0.05           # s, coarsest scanning step (also the sliding integrator's max step)
BLOCK = 16                # grid steps propagated at once
LIVE = 1e-13              # a term of g is dead when it is this small relative to the largest
DEAD_BAND = 1e-10         # g must pass this far (relative to |x|²‖S‖) beyond 0 to count as crossed
DIP_LEVEL = 0.05          # a Hermite minimum below this share of the end values is checked exactly
MAX_EIGVEC_COND = 1e10    # beyond this cond(V) the modal step rule is not trusted: fastest rate
MODAL_FLOOR = 1e3         # × eps × cond(V): modal components below it are rounding, not motion
REFINE_POINTS = 16        # grid points searched for the last inside point before brentq
REFINE_XTOL = 1e-15       # s (× max(1, t)): crossing times to the last bits
TINY = 1e-300             # guards divisions by an exactly zero quantity
# ---- surface logic (simulate.simulate_switched) -----------------------------------------
PUSH_TOL = 1e-12          # |dg/dt| below this (× |x|²‖S‖‖A‖) is tangency, not pushing
ON_SURFACE = 1e-14        # |g| below this (× |x|²‖S‖) at t = 0 counts as on the surface
MIN_PIECE = 1e-12         # s (× max(1, t)): a shorter mode (a grazing touch) is no piece
# ---- sliding ----------------------------------------------------------------------------
SLIDING_ATOL = 1e-14      # × max|x|: the motion is homogeneous, so atol scales with |x|
                          # (Python reference: × max|x0| of the slide; compiled: × max|x(t)|)
DIRECTION_TOL = 1e-10     # the closed-form tail needs κ·ε below this (ε: direction error)
SETTLE_WINDOW = 0.1       # s: the direction must stand still over this long to be tested
OFFSET_GROWTH = 100.0     # a slide's entry g may grow this much relative to |x|², no more
MAX_SLIDE_STEPS = 500_000  # steps per call (dense output ~0.3 kB each): a runaway is an error
EXIT_PROBES = 8           # the exit functions are also checked at this many points per step:
                          # an exit and a return within one step (the motion passing the
                          # cone's edge, where Sx = 0 and d1, d2 both change sign) leave the
                          # step ends' signs as they were

# slide() outcomes
REACHED_END, EXIT_TO_MODE1, EXIT_TO_MODE2, DIRECTION_SETTLED, STEP_TOO_SMALL, TOO_MANY_STEPS = \
    0, 1, 2, 3, -1, -2
