"""What /diagnostics says: one status per window (timings, the window's cameras, what is degraded), and
while no camera is calibrated, what the refiner waits for."""
from __future__ import annotations

OK, WARN, ERROR = 0, 1, 2


def window_status(cameras: list[str], window, frames: list, timing, stats, problems: dict[str, int],
                  uncalibrated: dict[str, int], dropped_windows: int, evicted: int) -> tuple[int, str, dict]:
    """(level, message, values) of a processed window. `cameras` in configured order; a window's active
    cameras are those with a calibrated view in one of its frames (not the synchroniser's state now)."""
    stopped = dict(stats.stopped_cameras)
    degraded = ([f"stopped cameras {', '.join(stopped)}"] * bool(stopped)
                + [f"uncalibrated cameras {', '.join(uncalibrated)}"] * bool(uncalibrated)
                + [f"{stats.uncalibrated_frames} frames dropped waiting for calibration"] * bool(stats.uncalibrated_frames)
                + [f"{k} x{v}" for k, v in problems.items()]
                + [f"{dropped_windows} windows dropped"] * bool(dropped_windows)
                + [f"{stats.out_of_order} frames out of order"] * bool(stats.out_of_order))
    active = [c for c in cameras if any(c in f.views for f in frames)]
    values = {"window": window.number, "frames": timing.frames, "new_frames": window.new_frames,
              "people": timing.people, "assemble_ms": f"{timing.assemble_s * 1e3:.1f}",
              **{f"stage_{k}_ms": f"{v * 1e3:.1f}" for k, v in timing.stages_s.items()},
              "publish_ms": f"{timing.publish_s * 1e3:.1f}", "queued_ms": f"{timing.queued_s * 1e3:.1f}",
              "latency_ms": f"{timing.latency_s * 1e3:.1f}",
              "active_cameras": ",".join(active), "views_per_frame": ",".join(str(len(f.views)) for f in frames),
              "stopped_cameras": ",".join(f"{c}@{last}" for c, last in stopped.items()),
              "uncalibrated_cameras": ",".join(f"{c}@{since}" for c, since in uncalibrated.items()),
              "uncalibrated_frames": stats.uncalibrated_frames, "frames_total": stats.frames,
              "dropped_windows": dropped_windows, "sync_evicted": evicted, "out_of_order": stats.out_of_order}
    return (WARN, "degraded: " + "; ".join(degraded), values) if degraded else (OK, "ok", values)


def waiting_status(wait, since: dict[str, int], stats) -> tuple[int, str, dict]:
    """(level, message, values) while frames are dropped for want of calibration (no window to report)."""
    values = {"state": "waiting for calibration", "active_cameras": "",
              "uncalibrated_cameras": ",".join(f"{c}@{since.get(c, wait.stamp_ns)}" for c in wait.cameras),
              "uncalibrated_frames": stats.uncalibrated_frames, "frames_total": stats.frames}
    return WARN, f"waiting for calibration: {wait.text}; {stats.uncalibrated_frames} frames dropped so far", values
