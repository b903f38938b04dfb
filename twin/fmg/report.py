"""``twin fmg report``: what the device's channels see, and how much each factor moves them.

- ranges: per channel min / percentiles / max of the counts over a mixed motion;
- pose: spread of the counts over held poses (same donning, no co-contraction);
- co-contraction: change of the counts at one fixed pose from co-contraction 0 to 1;
- donning: spread of the counts at that pose over re-donnings (different seeds).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twin.body.motion import REST_POSE_RAD, ArmMotion
from twin.fmg.device import SimulatedFsrDevice
from twin.fmg.donning import DONNING_SPEC, spec_dict, spec_digest
from twin.fmg.layout import N_FSR
from twin.fmg.plots import recording_figure
from twin.io import atomic_write_bytes, atomic_write_json

#: Held poses (ARM_JOINTS order, rad) for the pose sensitivity: rest, forward reach,
#: raised arm, flexed elbow, arm to the side.
REPORT_POSES_RAD = np.array(
    [
        REST_POSE_RAD,
        [1.4, 1.2, 0.0, 0.4, 0.0, 0.0, 0.0],
        [1.2, 1.8, 0.3, 0.8, 0.3, 0.0, 0.0],
        [1.0, 0.5, 0.2, 2.0, 0.5, 0.0, 0.2],
        [0.2, 1.3, -0.3, 0.6, 0.0, 0.0, 0.0],
    ]
)
HOLD_S = 2.0
N_DONNINGS = 6


def hold_motion(q: np.ndarray, co_contraction: float, seconds: float = HOLD_S) -> ArmMotion:
    """A still pose held for ``seconds`` at 100 Hz with a constant co-contraction."""
    n = round(seconds * 100)
    return ArmMotion(
        t_s=np.arange(n) / 100.0,
        arm_q_rad=np.tile(q, (n, 1)),
        co_contraction=np.full(n, co_contraction),
        source={"generator": "twin.fmg.report.hold_motion", "co_contraction": co_contraction},
    )


def _mean_counts(
    device: SimulatedFsrDevice, motion: ArmMotion, seed: int, session: int
) -> np.ndarray:
    donning = device.don(seed, session)
    frames, _ = device.counts(motion, donning, seed)
    return frames.counts[len(motion) // 2 :].astype(float).mean(axis=0)


def sensitivity(device: SimulatedFsrDevice, seed: int) -> dict[str, np.ndarray]:
    """Per-channel count spreads: over poses, co-contraction 0 -> 1, over donnings."""
    pose = np.array([_mean_counts(device, hold_motion(q, 0.0), seed, 0) for q in REPORT_POSES_RAD])
    q = REPORT_POSES_RAD[1]
    cc0 = _mean_counts(device, hold_motion(q, 0.0), seed, 0)
    cc1 = _mean_counts(device, hold_motion(q, 1.0), seed, 0)
    don = np.array([_mean_counts(device, hold_motion(q, 0.0), seed, s) for s in range(N_DONNINGS)])
    return {
        "pose_range_counts": pose.max(axis=0) - pose.min(axis=0),
        "co_contraction_delta_counts": cc1 - cc0,
        "donning_sd_counts": don.std(axis=0),
    }


def write_report(
    out: Path, motion: ArmMotion, seed: int = 0, device: SimulatedFsrDevice | None = None
) -> dict:
    """Simulate, measure and write ``report.json``, ``report.md`` and ``counts.png`` in ``out``.

    Args:
        out: the output folder.
        motion: the motion for the channel ranges (the CLI gives a mixed synthetic session).
        seed: seed of the donnings and the sensor noise.
        device: the simulated device; a default one when omitted.
    """
    out = Path(out)
    device = device if device is not None else SimulatedFsrDevice()
    # The motion's length in samples times its period (60 s for 6,000 frames at 100 Hz).
    seconds = round(len(motion) * float(np.mean(np.diff(motion.t_s))), 3)
    rec = device.record(motion, session=0, seed=seed)
    c = rec.frames.counts.astype(float)
    pct = np.percentile(c, [1, 50, 99], axis=0)
    sens = sensitivity(device, seed)
    span = pct[2] - pct[0]
    channels = [
        {
            "channel": i + 1,
            "section": device.layout.section[i],
            "min": int(c[:, i].min()),
            "p1": float(pct[0, i]),
            "median": float(pct[1, i]),
            "p99": float(pct[2, i]),
            "max": int(c[:, i].max()),
            "sd": float(c[:, i].std()),
            **{k: float(v[i]) for k, v in sens.items()},
        }
        for i in range(N_FSR)
    ]
    summary = {
        "seed": seed,
        "seconds": seconds,
        "median_span_p1_p99_counts": float(np.median(span)),
        "channels_span_below_20_counts": int((span < 20).sum()),
        "channels_span_above_100_counts": int((span > 100).sum()),
        "all_counts_within_0_1023": bool(c.min() >= 0 and c.max() <= 1023),
        "median_abs_co_contraction_delta_counts": float(
            np.median(np.abs(sens["co_contraction_delta_counts"]))
        ),
        "median_pose_range_counts": float(np.median(sens["pose_range_counts"])),
        "median_donning_sd_counts": float(np.median(sens["donning_sd_counts"])),
    }
    result = {
        "summary": summary,
        "channels": channels,
        "donning_spec_digest": spec_digest(),
        "donning_spec": spec_dict(),
    }
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "report.json", result)
    lines = [
        "# FMG device report",
        "",
        f"Mixed synthetic motion, {seconds:g} s, seed {seed}; pose, co-contraction and donning"
        " at held poses.",
        "",
        *(f"- {k}: {v:.1f}" if isinstance(v, float) else f"- {k}: {v}" for k, v in summary.items()),
        "",
        "| ch | section | min | p1 | median | p99 | max | sd | pose range | cc 0->1 | donning sd |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        *(
            f"| {r['channel']} | {r['section']} | {r['min']} | {r['p1']:.0f} | {r['median']:.0f} | "
            f"{r['p99']:.0f} | {r['max']} | {r['sd']:.1f} | {r['pose_range_counts']:.0f} | "
            f"{r['co_contraction_delta_counts']:+.0f} | {r['donning_sd_counts']:.0f} |"
            for r in channels
        ),
        "",
        "## Donning spec",
        "",
        "```",
        donning_spec_text(),
        "```",
        "",
    ]
    atomic_write_bytes(out / "report.md", "\n".join(lines).encode())
    recording_figure(
        rec.frames.t_s, rec.frames.counts, out / "counts.png", title="mixed motion: counts"
    )
    return result


def donning_spec_text() -> str:
    """The donning spec as text: name, distribution, physical range, unit, scope, source."""
    lines = [f"donning spec {spec_digest()} (draws truncated to the physical range):"]
    for v in DONNING_SPEC:
        scope = "per button" if v.per_button else "per session"
        lines.append(
            f"  {v.name}: {v.dist}({v.loc:g}, {v.scale:g}) in [{v.low:g}, {v.high:g}] {v.unit}, "
            f"{scope}; {v.source}"
        )
    return "\n".join(lines)
