"""The default layout of every recording, and the recording stream that carries it."""

from __future__ import annotations

import os

import rerun as rr
import rerun.blueprint as rrb

from selfrescue_mj.viz.rerun_log.names import (
    APPLICATION_ID,
    CAMERA,
    EPISODE_EPSILON,
    EPISODE_ESCAPED,
    EPISODE_RETURN,
    EPISODE_STEPS,
    EPISODES,
    OUTCOMES,
    PHASE,
    PHASE_POLICY,
    PHASE_SHARED,
    PHASE_VALUE,
    SERIES,
    SERIES_ACTION,
    SERIES_REWARD,
    SERIES_V,
    SERIES_X,
    STEP,
    WORLD,
)

EYE = (-0.3, -1.55, 0.5)
"""Default camera of the 3D view, in paper units (times the scale): in front of the pit, a little above."""
EYE_TARGET = (-0.25, 0.0, -0.05)
"""Where it looks: the middle of the pit, between the wall and the goal."""


def blueprint(scale: float = 1.0, video: bool = False) -> rrb.Blueprint:
    """The default layout: the 3D pit beside the two phase planes, time series and outcomes below;
    with ``video``, the side camera's rendered frames under the 3D view."""
    eye = rrb.EyeControls3D(position=[scale * c for c in EYE], look_target=[scale * c for c in EYE_TARGET], eye_up=[0.0, 0.0, 1.0])
    pit = rrb.Spatial3DView(origin=WORLD, name="pit", eye_controls=eye)
    if video:
        pit = rrb.Vertical(pit, rrb.Spatial2DView(origin=CAMERA, name="side camera (rendered by MuJoCo)"))
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                pit,
                rrb.Vertical(
                    rrb.Spatial2DView(origin=PHASE, contents=[PHASE_POLICY, *PHASE_SHARED], name="phase (x, v): greedy action (blue left, grey coast, orange right)"),
                    rrb.Spatial2DView(origin=PHASE, contents=[PHASE_VALUE, *PHASE_SHARED], name="phase (x, v): value max_a Q"),
                ),
                column_shares=[3, 2],
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin=SERIES_X, name="x"),
                rrb.TimeSeriesView(origin=SERIES_V, name="v"),
                rrb.TimeSeriesView(origin=SERIES, contents=[SERIES_ACTION, f"{SERIES_REWARD}/**"], name="action u and reward"),
                rrb.Tabs(
                    rrb.TimeSeriesView(origin=EPISODE_STEPS, name="steps per episode"),
                    rrb.TimeSeriesView(origin=EPISODE_RETURN, name="return per episode"),
                    rrb.TimeSeriesView(origin=EPISODES, contents=[EPISODE_ESCAPED, EPISODE_EPSILON], name="escaped, epsilon"),
                    rrb.TextLogView(origin=OUTCOMES, name="outcomes"),
                ),
            ),
            row_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=STEP),
        collapse_panels=True,
    )


def new_recording(path: str | os.PathLike, *extra_sinks, scale: float = 1.0, recording_id: str | None = None,
                  video: bool = False) -> rr.RecordingStream:
    """A recording stream writing to ``path`` (and to ``extra_sinks``, e.g. a served viewer), with the
    default blueprint for a world of ``scale`` (and the camera view with ``video``) attached.
    Nothing global: the stream is passed to whatever logs."""
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    layout = blueprint(scale, video)
    if extra_sinks:
        rec.set_sinks(rr.FileSink(str(path)), *extra_sinks, default_blueprint=layout)
    else:
        rec.save(path, default_blueprint=layout)
    return rec
