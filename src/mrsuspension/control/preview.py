"""The preview channel of the law interface: road heights ahead of the wheel.

Alongside the state and the road height now, the engine gives every law of a
scenario with a preview source a *window* of road heights on the controller
grid, in the law's own state vector ``cs``:

* ``cs[PREVIEW_AT]``: w, the number of window points (0: no preview; every
  law state has this slot, zero unless the engine writes it);
* ``cs[PREVIEW_AT + 1 + m]``, m = 0 .. w - 1: the height [m] given for the
  road point the wheel reaches m controller samples from now;
* ``cs[PREVIEW_AT + 1 + w + m]``: 1.0 where that height is fresh, 0.0 where
  it is held from an earlier scan (a dropout, the sensor's latency, the end of
  a wheelbase preview).

The engine writes the window before each call of the law
(:func:`write_window`, from the scans of :func:`mrsuspension.preview_sensor.preview_track`); laws that do not read it
are unchanged. A law reads it with :func:`window_points` and
:func:`window_road`, elementwise functions in the subset that numpy, numba
and the C translator share.
"""
from __future__ import annotations

__all__ = ["PREVIEW_AT", "write_window", "load_window", "window_points", "window_road", "fill_unscanned_start"]

#: Offset of the window-length slot in a law's state: after every law's own state
#: (the predictor's 8 slots and ring of 120 currents, then up to 144 more, the mpc
#: law's solver state; :mod:`.laws` and :mod:`.mpc` check their layouts against it).
PREVIEW_AT = 272


def window_points(cs):
    """Number of window points the engine gave the law (0: no preview)."""
    return int(cs[PREVIEW_AT])


def window_road(cs, u, zr, vr, dtc):
    """Road height [m] ``u`` controller samples from now (u >= 0, fractional).

    Linear between the window's points, anchored on the law's road height now
    ``zr``: the window gives the change of the road from its first point, so a
    constant sensor bias cancels. Past the window's last point the road goes on
    with the velocity ``vr`` [m/s] (the law's road-velocity estimate) over the
    sample time ``dtc`` [s]. Call only when :func:`window_points` is positive.
    """
    w = int(cs[PREVIEW_AT])
    base = PREVIEW_AT + 1
    if u >= w - 1:
        return zr + (cs[base + w - 1] - cs[base]) + vr * (u - (w - 1)) * dtc
    m = int(u)
    frac = u - m
    return zr + (cs[base + m] - cs[base]) + frac * (cs[base + m + 1] - cs[base + m])


def fill_unscanned_start(cs, vr, dtc):
    """Replace the window's held points before its first fresh one by the road
    extrapolated with the velocity ``vr`` [m/s]; returns the first fresh point's index.

    Before the sensor has scanned the road near the wheel (the first
    ``lookahead_s`` of a record, or a dropout or latency over the first points)
    those points hold 0 m or an older scan, and :func:`window_road`, which
    anchors the window's first point on the law's road height now, would read
    a flat road and then a step where the fresh scans begin. Here the road up
    to the first fresh point k0 goes on from the height now with ``vr``
    (``window_road`` then reads zr + vr u dtc for u <= k0) and the fresh points
    keep their differences from point k0 (a constant sensor bias still
    cancels); with no fresh point every point follows ``vr``. Call only when
    :func:`window_points` is positive; a window whose first point is fresh is
    left as it is. Elementwise.
    """
    w = int(cs[PREVIEW_AT])
    base = PREVIEW_AT + 1
    k0 = w
    for mm in range(w):
        m = w - 1 - mm
        if cs[base + w + m] > 0.5:
            k0 = m
    anchor = cs[base + k0 - 1]
    end = k0 - 1
    if k0 < w:
        anchor = cs[base + k0]
        end = k0
    for m in range(k0):
        cs[base + m] = anchor - vr * (end - m) * dtc
    return k0


def write_window(cs, at, j, heights, good, n_look, n_lat, n_ts):
    """Write the preview window of controller sample ``j`` into a law's state.

    The preview channel of the law interface: ``cs[at]`` = w = n_look + 1
    (the number of window points), ``cs[at + 1 + m]`` the height given for the
    road point the wheel reaches at sample j + m [m] and ``cs[at + 1 + w + m]``
    1.0 where that height is the scan covering the point (arrived, not lost),
    0.0 where it is held (m = 0 .. w - 1). ``heights``/``good`` are a
    :class:`mrsuspension.preview_sensor.PreviewTrack`'s arrays. Elementwise (numpy and the compiled kernel
    call this one source).
    """
    w = n_look + 1
    cs[at] = float(w)
    last = heights.shape[0] - 1
    arrived = (j - n_lat) // n_ts            # newest scan that has reached the controller
    if arrived > last:
        arrived = last
    # cover = (j + m - n_look) // n_ts, the scan that reads point j + m, kept as
    # cover * n_ts + rem = j + m - n_look (0 <= rem < n_ts) from one point to the next:
    # the same integers without a division per point.
    cover = (j - n_look) // n_ts
    rem = (j - n_look) - cover * n_ts
    for m in range(w):
        if m > 0:
            rem = rem + 1
            if rem == n_ts:
                rem = 0
                cover = cover + 1
        use = min(cover, arrived)
        h = 0.0
        f = 0.0
        if use >= 0:
            h = heights[use]
            if cover >= 0 and cover <= arrived and good[cover] > 0.0:
                f = 1.0
        cs[at + 1 + m] = h
        cs[at + 1 + w + m] = f


def load_window(cs, at, w, heights, fresh):
    """Write a window handed in by a caller (the runtime, the exported C) into a law's state.

    ``heights``/``fresh`` have ``w`` points (layout as :func:`write_window`). A
    non-finite height is replaced by the nearest finite one before it (0 m before
    any) and flagged held; a flag counts as fresh only when above 0.5. Elementwise.
    """
    cs[at] = float(w)
    last = 0.0
    for m in range(w):
        h = heights[m]
        f = fresh[m]
        if h - h == 0.0:            # finite (NaN and inf fail)
            last = h
            cs[at + 1 + m] = h
            cs[at + 1 + w + m] = 1.0 if f > 0.5 else 0.0
        else:
            cs[at + 1 + m] = last
            cs[at + 1 + w + m] = 0.0
