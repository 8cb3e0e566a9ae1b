"""A terminal view of the highway (paper §5.2): the road as text lines.

Plain library code (no terminal control, no rclpy): :func:`render_road`
returns the lines for one state and, optionally, the decision taken in it;
a caller prints them (``irldc-highway``, or a ROS teleop node). Colours are
ANSI escapes and off by default, so the lines are also fit for logs and tests.

The road is drawn from the far end of the window (top) down to the learner's
row (``gap = 0``, bottom); lane dividers scroll one dash per decision so that
a person sees the road move even when the traffic pattern repeats::

      left  middle right
    |                    |
    | [==] :      :      |   2 ahead
    |               [==] |   1 ahead
    |      : /^^\\ :      |   alongside
    |                    |
     high speed, middle lane          decision 12: speed up ^^
"""

from __future__ import annotations

from .highway import ACTION_WORDS, N_LANES, HighwayWorld

CELL = 6                       # characters per lane
CAR, LEARNER, CRASH = " [==] ", " /^^\\ ", " *XX* "
ARROWS = ("<-", "->", "^^", "vv", "--")     # per action: left, right, speed up, slow down, keep
ANSI = {"car": "\x1b[33m", "learner": "\x1b[1;36m", "crash": "\x1b[1;41;97m", "dim": "\x1b[2m",
        "good": "\x1b[32m", "bad": "\x1b[31m", "bold": "\x1b[1m", "reset": "\x1b[0m"}


def _paint(text, style, colour):
    return f"{ANSI[style]}{text}{ANSI['reset']}" if colour and style else text


def render_road(world: HighwayWorld, state, action=None, *, step=None, critique=None, colour=False,
                title=None, status=None):
    """The lines of the road in ``state`` (and the decision ``action`` taken there).

    ``step``: the decision's number (also scrolls the dashes); ``critique``: ``+1``/``-1``
    to show the teacher's verdict on the decision; ``title`` and ``status``: a header line
    and a footer line. ``colour=True`` adds ANSI colours.
    """
    st = world.state_of(state)
    W = world.window
    tick = 0 if step is None else int(step)
    lines = []
    if title:
        lines.append(_paint(title, "bold", colour))
    lines.append(" " + " ".join(name.center(CELL) for name in world.lanes).rstrip())
    lines.append(_border(tick + W, colour))
    for gap in range(W - 1, -1, -1):
        cells = []
        for lane in range(N_LANES):
            if lane == st.lane and gap == 0:
                crash = st.gaps[lane] == 0
                cells.append(_paint(CRASH if crash else LEARNER, "crash" if crash else "learner", colour))
            elif st.gaps[lane] == gap:
                cells.append(_paint(CAR, "car", colour))
            else:
                cells.append(" " * CELL)
        divider = ":" if (tick + gap) % 2 == 0 else " "
        row = "|" + divider.join(cells) + "|"
        label = "alongside" if gap == 0 else f"{gap} ahead"
        lines.append(f"{row}   {_paint(label, 'dim', colour)}")
    lines.append(_border(tick - 1, colour))
    where = f" {world.speed_names[st.speed]} speed, {world.lanes[st.lane]} lane"
    if world.is_collision[int(state)]:
        where += "  " + _paint("COLLISION", "crash", colour)
    if action is not None:
        number = "" if step is None else f" {int(step)}"
        verdict = ""
        if critique is not None:
            verdict = "  " + (_paint("good", "good", colour) if critique > 0 else _paint("bad", "bad", colour))
        pad = " " * max(1, 34 - len(strip_ansi(where)))
        where = f"{where}{pad}decision{number}: {ACTION_WORDS[int(action)]} {ARROWS[int(action)]}{verdict}"
    lines.append(where.rstrip())
    if status:
        lines.append(status)
    return lines


def _border(tick, colour):
    divider = ":" if tick % 2 == 0 else " "
    return "|" + divider.join([" " * CELL] * N_LANES) + "|"


def strip_ansi(text):
    """The text without ANSI colour escapes (for widths and tests)."""
    out, i = [], 0
    while i < len(text):
        if text[i] == "\x1b" and i + 1 < len(text) and text[i + 1] == "[":
            j = i + 2
            while j < len(text) and not text[j].isalpha():
                j += 1
            i = j + 1
            continue
        out.append(text[i])
        i += 1
    return "".join(out)
