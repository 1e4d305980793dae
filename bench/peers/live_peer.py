#!/usr/bin/env python3
"""A live FilterPy estimator process on the pipeline (iceoryx2 0.10 Python bindings).

It subscribes to the radar service of a run, steps a FilterPy EKF (CTRV) or IMM (CV + CT) -- the
same filters as bench/peers/filterpy_peer.py -- on every radar sample, and publishes one
estimate per radar `seq` on the estimate service through the wire ABI of the wire crate, so the
monitor measures it like any Rust estimator (it learns name and algorithm from the payload;
algorithm code 0 = "other").

    bench/peers/live_peer.py --run-id R [--name filterpy-ekf] [--kind ekf|imm]
                             [--rate-hz 100] [--sigma 0.1]
    bench/peers/live.sh      (starts monitor, Rust estimators, this peer and the emulator)

The ABI and the service settings come from launch/ycoo_wire.py, built at import from
launch/ycoo_wire.json (generated from the wire crate by `pipeline-tool python-abi`): ctypes structures with the Rust type names (iceoryx2 compares type
name, size and alignment when a service is opened, so a mismatch is refused, not misread); the
ports and the wait loop from launch/ycoo_peer.py. Start-up as the Rust estimators: estimate
publisher before radar subscriber. The filter starts from a line fit of the first 0.1 s of
samples (until then the estimate is the latest measured position with the fitted heading and
speed so far, zero before two samples, and status ACQUIRING, as replay::Tracker does). Stops on
SIGTERM / SIGINT.
"""

import argparse
import math
import os
import sys

import iceoryx2 as iox2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from filterpy_peer import Runner, line_fit  # noqa: E402  (same directory)

# --- wire ABI (launch/ycoo_wire.py, built from ycoo_wire.json) and ports (launch/ycoo_peer.py) ---
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "launch"))
from ycoo_wire import (  # noqa: E402
    ACQUIRING,
    COASTING,
    DIVERGED,
    GATED,
    MEASUREMENT_USED,
    RADAR_VALID,
)
from ycoo_peer import EstimatorPorts  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run-id", required=True, help="the pipeline's run id")
    ap.add_argument("--name", default=None, help="estimator name on the wire (1-32 bytes)")
    ap.add_argument("--kind", choices=["ekf", "imm"], default="ekf", help="the FilterPy filter")
    ap.add_argument("--rate-hz", type=float, default=1000.0, help="nominal radar rate")
    ap.add_argument("--sigma", type=float, default=0.1, help="per-axis measurement sigma [m]")
    args = ap.parse_args()
    name = args.name or f"filterpy-{args.kind}"
    if not (args.rate_hz > 0 and args.sigma >= 0):
        print("live_peer: --rate-hz must be > 0 and --sigma >= 0", file=sys.stderr)
        return 2
    try:
        ports = EstimatorPorts(iox2, args.run_id, name)
    except ValueError as err:
        print(f"live_peer: --name: {err}", file=sys.stderr)
        return 2

    runner = Runner(args.kind, args.sigma, args.rate_hz)
    nan = float("nan")

    def answer(r, e) -> None:
        valid = r.flags & RADAR_VALID != 0 and math.isfinite(r.x_m) and math.isfinite(r.y_m)
        z = np.array([r.x_m, r.y_m]) if valid else None
        try:
            x = runner.step(r.t_sim_s, z)
        except (np.linalg.LinAlgError, ValueError):
            x = np.full(5, nan)
        if x is None:  # acquiring: as replay::Tracker, the latest position and the fit so far
            e.status = ACQUIRING | (MEASUREMENT_USED if valid else COASTING)
            fit = line_fit(runner.acq) if len(runner.acq) >= 2 else None
            last = runner.acq[-1] if runner.acq else (0.0, nan, nan)
            e.x_m, e.y_m = last[1], last[2]
            e.v_mps, e.psi_rad = (float(fit[2]), float(fit[3])) if fit is not None else (0.0, 0.0)
        else:
            e.status = MEASUREMENT_USED if runner.last_used else COASTING
            if valid and not runner.last_used:
                e.status |= GATED
            if not np.all(np.isfinite(x)):
                e.status |= DIVERGED
            e.x_m, e.y_m, e.v_mps, e.psi_rad = (float(x[0]), float(x[1]), float(x[2]), float(x[3]))
            P = runner.filter.P
            for k in range(4):
                e.variance[k] = float(P[k, k])

    print(f"{name}: FilterPy {args.kind} on run '{args.run_id}', waiting for radar", file=sys.stderr, flush=True)
    answered = ports.serve(answer)
    print(f"{name}: stopping: {answered} estimates published", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
