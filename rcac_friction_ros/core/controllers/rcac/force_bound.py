"""The force bound that grows (docs/control.md, "A force bound that grows"): the ``bound`` array of
:class:`~.kernel.RcacArrays`, indexed by the BOUND_* constants, and :func:`bounded_limit`."""

from __future__ import annotations

import math

from numba import njit

BOUND_LIMIT = 0  # the force limit now (N); inf without saturation
BOUND_CEILING = 1  # the most it grows to (N)
BOUND_GROWTH = 2  # factor per window that trips (1: a fixed limit)
BOUND_WINDOW = 3  # control samples per window
BOUND_COUNT = 4  # control samples of this window so far
BOUND_SATURATED = 5  # of them, samples whose unclipped force exceeded the limit
BOUND_SUM_Z2 = 6  # sum of z^2 over this window (m^2)
BOUND_SUM_R2 = 7  # sum of r^2 over this window (m^2)
BOUND_GREW = 8  # 1 after a window grew the limit, until the output follows again
BOUND_STUCK_RUN = 9  # consecutive windows that saturated with the output barely moving
BOUND_Y_MIN = 10  # the range of y = r - z over this window (m)
BOUND_Y_MAX = 11
BOUND_R_MIN = 12  # the range of r over this window (m)
BOUND_R_MAX = 13
BOUND_SQRT_WEIGHT = 14  # sqrt(R_u) now: a restart lowers it
BOUND_WEIGHT_OFFSET = 15  # rho: the loop gain is about 1 / (|H_d| (R_u + rho) / rho)
BOUND_RESTART = 16  # 1: force_limit_restart
BOUND_START_LIMIT = 17  # force_limit_n (N)
BOUND_SQRT_ALPHA = 18  # sqrt(alpha): S of P0
BOUND_THETA0 = 19  # theta0
BOUND_PENDING = 20  # 1: restart the learning at this sample
BOUND_RESTARTS = 21  # restarts so far
BOUND_SIZE = 22
BOUND_STUCK_RANGE = 0.5
"""...and the output's range over the window is below this fraction of the command's."""
BOUND_STUCK_WINDOWS = 4
"""The limit grows after this many such windows in a row (and after each one more)."""
BOUND_HEADROOM = 2.0
"""Once the output follows again after the limit grew, the limit is multiplied by this."""
BOUND_SATURATED_FRACTION = 0.5
"""A window trips when more than this fraction of its samples saturated..."""
BOUND_STUCK_ERROR = 0.5
"""...and its sum of z^2 is above this fraction of its sum of r^2 (RMS z > 0.71 RMS r: the
output barely moves)."""


@njit(cache=True, inline='always')
def bounded_limit(bound, control, performance, reference):
    """The force limit for this sample, after counting it into the growth window. A window
    is stuck when the force saturated more than BOUND_SATURATED_FRACTION of the time while the
    output barely moved: sum z^2 above BOUND_STUCK_ERROR sum r^2 and the range of y = r - z
    below BOUND_STUCK_RANGE of the range of r (of RMS z for a constant r): a limit below what
    the motion takes, e.g. the break-away force (a mass swinging at the limit while it learns
    moves, and is not stuck).
    After BOUND_STUCK_WINDOWS stuck windows in a row the limit grows by BOUND_GROWTH per stuck
    window, up to BOUND_CEILING; the first window that is not stuck after a growth multiplies
    it by BOUND_HEADROOM and, with force_limit_restart, restarts the learning (theta0, P0) with
    (R_u + rho) / rho divided by the growth force_limit / force_limit_n: the stiffer loop the
    friction the growth revealed asks for (docs/control.md, "A force bound that grows")."""
    limit = bound[BOUND_LIMIT]
    if bound[BOUND_GROWTH] == 1.0:
        return limit
    if abs(control) > limit:
        bound[BOUND_SATURATED] += 1.0
    output = reference - performance
    if bound[BOUND_COUNT] == 0.0:
        bound[BOUND_Y_MIN] = bound[BOUND_Y_MAX] = output
        bound[BOUND_R_MIN] = bound[BOUND_R_MAX] = reference
    bound[BOUND_Y_MIN] = min(bound[BOUND_Y_MIN], output)
    bound[BOUND_Y_MAX] = max(bound[BOUND_Y_MAX], output)
    bound[BOUND_R_MIN] = min(bound[BOUND_R_MIN], reference)
    bound[BOUND_R_MAX] = max(bound[BOUND_R_MAX], reference)
    bound[BOUND_SUM_Z2] += performance * performance
    bound[BOUND_SUM_R2] += reference * reference
    bound[BOUND_COUNT] += 1.0
    if bound[BOUND_COUNT] >= bound[BOUND_WINDOW]:
        output_range = bound[BOUND_Y_MAX] - bound[BOUND_Y_MIN]
        # what the output should cover: the command's range, or (a constant command) the error
        command_range = max(
            bound[BOUND_R_MAX] - bound[BOUND_R_MIN],
            math.sqrt(bound[BOUND_SUM_Z2] / bound[BOUND_COUNT]),
        )
        stuck = (
            bound[BOUND_SUM_Z2] > BOUND_STUCK_ERROR * bound[BOUND_SUM_R2]
            and output_range < BOUND_STUCK_RANGE * command_range
        )
        if stuck and bound[BOUND_SATURATED] > BOUND_SATURATED_FRACTION * bound[BOUND_COUNT]:
            bound[BOUND_STUCK_RUN] += 1.0
        else:
            bound[BOUND_STUCK_RUN] = 0.0
        if bound[BOUND_STUCK_RUN] >= BOUND_STUCK_WINDOWS:
            bound[BOUND_LIMIT] = min(limit * bound[BOUND_GROWTH], bound[BOUND_CEILING])
            bound[BOUND_GREW] = 1.0
        elif not stuck and bound[BOUND_GREW] != 0.0:  # it follows now: leave it headroom
            if bound[BOUND_RESTART] != 0.0:  # (R_u + rho) / rho over the growth, theta0, P0
                offset = bound[BOUND_WEIGHT_OFFSET]
                ratio = bound[BOUND_START_LIMIT] / limit
                weight = max((bound[BOUND_SQRT_WEIGHT] ** 2 + offset) * ratio - offset, 0.0)
                bound[BOUND_SQRT_WEIGHT] = math.sqrt(weight)
                bound[BOUND_PENDING] = 1.0
                bound[BOUND_RESTARTS] += 1.0
            bound[BOUND_LIMIT] = min(limit * BOUND_HEADROOM, bound[BOUND_CEILING])
            bound[BOUND_GREW] = 0.0
        bound[BOUND_SUM_Z2] = 0.0
        bound[BOUND_SUM_R2] = 0.0
        bound[BOUND_COUNT] = 0.0
        bound[BOUND_SATURATED] = 0.0
    return limit
