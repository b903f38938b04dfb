"""The default layout of a recording: the scene big on the left, the evidence on the right."""

from __future__ import annotations

import rerun.blueprint as rrb

#: Entity roots the panels show (see docs/recordings.md for the full tree).
FSR_ROOT = "fsr"
METRICS_ROOT = "metrics"
STATE_ROOT = "state"
EVENTS = "events"
VERDICT = "verdict"
#: The 3D view's camera: in front of the user's right side, looking at the shared space
#: between the user (at the origin, facing +X) and the robot.
EYE_POSITION_M = (0.9, -2.3, 2.0)
EYE_TARGET_M = (0.35, 0.0, 0.8)


def default_blueprint(with_fsr: bool = True) -> rrb.Blueprint:
    """3D view | verdict, FSR series, clearance and error, state timeline, event log.

    The robot's path speed is recorded (``metrics/path_speed``) but left out of the
    clearance plot, whose unit is mm; the state timeline shows it as moving/paused.

    Args:
        with_fsr: include the FSR panel (a trial without a sensor stream has none).
    """
    right: list[rrb.View] = [rrb.TextDocumentView(origin=VERDICT, name="Verdict")]
    shares = [1.0]
    if with_fsr:
        right.append(rrb.TimeSeriesView(origin=FSR_ROOT, name="FSR counts (32 channels)"))
        shares.append(3.0)
    right += [
        rrb.TimeSeriesView(
            origin=METRICS_ROOT,
            contents=["+ $origin/clearance_mm", "+ $origin/error_mm"],
            name="Clearance and estimate error (mm)",
        ),
        rrb.StateTimelineView(origin=STATE_ROOT, name="Robot and sensor state"),
        rrb.TextLogView(origin=EVENTS, name="Events"),
    ]
    shares += [3.0, 2.0, 2.0]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(
                origin="world",
                name="Workstation",
                background=rrb.BackgroundKind.GradientDark,
                eye_controls=rrb.EyeControls3D(
                    position=EYE_POSITION_M, look_target=EYE_TARGET_M, eye_up=(0.0, 0.0, 1.0)
                ),
            ),
            rrb.Vertical(*right, row_shares=shares),
            column_shares=[3.0, 2.0],
        ),
        collapse_panels=True,
    )


def replay_blueprint() -> rrb.Blueprint:
    """A replayed stream: FSR series and the estimate | decision lane and event log."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.TimeSeriesView(origin=FSR_ROOT, name="FSR counts (32 channels)"),
            rrb.Vertical(
                rrb.Spatial3DView(origin="world", name="Estimate (shoulder frame)"),
                rrb.StateTimelineView(origin=STATE_ROOT, name="Decision"),
                rrb.TextLogView(origin=EVENTS, name="Events"),
                row_shares=[3.0, 1.0, 2.0],
            ),
            column_shares=[3.0, 2.0],
        ),
        collapse_panels=True,
    )
